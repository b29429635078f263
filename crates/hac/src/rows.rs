//! Row access into the flat per-environment buffers (`n` rows of `d` values, row `e` at `e·d..(e+1)·d`).

/// Row `e` of a buffer of rows of `d` values.
#[inline]
pub(crate) fn row(v: &[f32], e: usize, d: usize) -> &[f32] {
    &v[e * d..(e + 1) * d]
}

/// Row `e` of a buffer of rows of `d` values, mutable.
#[inline]
pub(crate) fn row_mut(v: &mut [f32], e: usize, d: usize) -> &mut [f32] {
    &mut v[e * d..(e + 1) * d]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_are_consecutive_slices_of_d_values() {
        let mut v: Vec<f32> = (0..6).map(|x| x as f32).collect();
        assert_eq!(row(&v, 0, 3), &[0.0, 1.0, 2.0]);
        assert_eq!(row(&v, 1, 3), &[3.0, 4.0, 5.0]);
        assert_eq!(row(&v, 2, 2), &[4.0, 5.0]);
        row_mut(&mut v, 1, 2).copy_from_slice(&[9.0, 8.0]);
        assert_eq!(v, [0.0, 1.0, 9.0, 8.0, 4.0, 5.0]);
    }
}
