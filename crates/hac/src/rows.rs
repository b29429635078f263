//! Row access into the flat per-environment buffers (`n` rows of `d` values, row `e` at `e·d..(e+1)·d`):
//! [`hacesak_env::row`] and [`hacesak_env::row_mut`], under the paths this crate's modules name.

pub(crate) use hacesak_env::{row, row_mut};
