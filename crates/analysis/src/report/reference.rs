//! Published learning curves drawn beside a report's own ([`Reference`]): another implementation's logged
//! success against training episodes (HAC's authors' Ant Four Rooms log, say), read from a CSV file of points.

use std::collections::BTreeMap;
use std::path::Path;

use super::{ReportError, overlay_error, read_columns, report_metrics};

/// The most points a reference file may hold (a curve is a few dozen evaluations).
pub const MAX_POINTS: usize = 100_000;

/// A learning curve from elsewhere: greedy success against training episodes on a task, drawn dashed on the
/// report's plots of that measure against episodes and listed in `report.md`.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    /// The task (`env` of the runs it is drawn with).
    pub env: String,
    /// Who measured it, as the legend names it.
    pub name: String,
    /// The success measure it is drawn with (`success_hac`, `success_final_l2` or `success_task`).
    pub measure: String,
    /// `(training episodes, success)`, in increasing episodes.
    pub points: Vec<(f64, f64)>,
}

/// Reads reference curves from a CSV file with the header `env,name,measure,train_episodes,success` (more
/// columns are allowed and ignored), one row per point; the rows of one `(env, name, measure)` make one curve,
/// in the order of their first row. A missing file, a missing column, an unknown measure, a success outside
/// `[0, 1]`, a negative or repeated episode count or a malformed row is an error naming the file and line.
pub fn read_references(path: &Path) -> Result<Vec<Reference>, ReportError> {
    let bad = |msg: String| overlay_error(path, msg);
    let rows = read_columns(path, ["env", "name", "measure", "train_episodes", "success"])?;
    if rows.len() > MAX_POINTS {
        return Err(bad(format!("more than {MAX_POINTS} points")));
    }
    let measures: Vec<&str> = report_metrics().iter().map(|m| m.0).collect();
    // Each curve, with its points and the lines they came from until they are sorted and checked.
    type Points = Vec<(f64, f64, usize)>;
    let mut curves: Vec<(Reference, Points)> = Vec::new();
    let mut at: BTreeMap<(String, String, String), usize> = BTreeMap::new();
    for (line_no, [env, name, measure, x, y]) in rows {
        if env.is_empty() || name.is_empty() {
            return Err(bad(format!("line {line_no}: env and name must not be empty")));
        }
        if !measures.contains(&measure.as_str()) {
            return Err(bad(format!("line {line_no}: measure `{measure}` is not one of {}", measures.join(", "))));
        }
        let num = |s: &str| s.parse::<f64>().map_err(|_| bad(format!("line {line_no}: `{s}` is not a number")));
        let (x, y) = (num(&x)?, num(&y)?);
        if !(x.is_finite() && x >= 0.0) {
            return Err(bad(format!("line {line_no}: train_episodes {x} must be a finite count ≥ 0")));
        }
        if !(0.0..=1.0).contains(&y) {
            return Err(bad(format!("line {line_no}: success {y} is not in [0, 1]")));
        }
        let i = *at.entry((env.clone(), name.clone(), measure.clone())).or_insert_with(|| {
            curves.push((Reference { env, name, measure, points: Vec::new() }, Vec::new()));
            curves.len() - 1
        });
        curves[i].1.push((x, y, line_no));
    }
    let mut out = Vec::with_capacity(curves.len());
    for (mut r, mut points) in curves {
        // Sorted by episodes (stable: a repeated count keeps its file order), so a repeat is a neighbour and
        // the second of the two is the later line.
        points.sort_by(|a, b| a.0.total_cmp(&b.0));
        if let Some(w) = points.windows(2).find(|w| w[0].0 == w[1].0) {
            let (x, line_no) = (w[1].0, w[1].2);
            return Err(bad(format!("line {line_no}: a second point of `{}` at {x} episodes", r.name)));
        }
        r.points = points.into_iter().map(|(x, y, _)| (x, y)).collect();
        out.push(r);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn references_are_read_as_curves_and_bad_files_are_refused_naming_the_line() {
        let d = std::env::temp_dir().join(format!("hacesak-references-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let p = d.join("r.csv");
        let text = "env,name,measure,train_episodes,success,source\n\
                    ant-four-rooms,authors,success_hac,100,0.1,log\n\
                    ant-four-rooms,authors,success_hac,0,0,log\n\n\
                    ant-reacher,port,success_hac,0,0.2,fig\n\
                    ant-four-rooms,authors,success_hac,200,0.5,log\n";
        std::fs::write(&p, text).unwrap();
        let r = read_references(&p).unwrap();
        assert_eq!(r.len(), 2);
        assert_eq!(
            (r[0].env.as_str(), r[0].name.as_str(), r[0].measure.as_str()),
            ("ant-four-rooms", "authors", "success_hac")
        );
        assert_eq!(r[0].points, vec![(0.0, 0.0), (100.0, 0.1), (200.0, 0.5)], "sorted by episodes");
        assert_eq!(r[1].points, vec![(0.0, 0.2)]);
        let h = "env,name,measure,train_episodes,success\n";
        for (text, want) in [
            (String::new(), "empty".to_string()),
            ("env,name,measure,success\nx,y,success_hac,1\n".into(), "no `train_episodes` column".into()),
            (format!("{h}a,b,reward,0,0.5\n"), "line 2: measure `reward` is not one of".into()),
            (format!("{h}a,b,success_hac,0,1.5\n"), "line 2: success 1.5 is not in [0, 1]".into()),
            (format!("{h}a,b,success_hac,0,NaN\n"), "is not in [0, 1]".into()),
            (format!("{h}a,b,success_hac,-1,0.5\n"), "must be a finite count".into()),
            (format!("{h}a,b,success_hac,inf,0.5\n"), "must be a finite count".into()),
            (format!("{h}a,b,success_hac,often,0.5\n"), "line 2: `often` is not a number".into()),
            (format!("{h}a,b,success_hac,0\n"), "line 2: 4 fields, the header has 5".into()),
            (format!("{h},b,success_hac,0,0.5\n"), "must not be empty".into()),
            (format!("{h}a,b,success_hac,0,0.5\na,b,success_hac,0,0.6\n"), "line 3: a second point".into()),
            (
                format!(
                    "{h}a,b,success_hac,0,0.5\na,b,success_hac,9,0.6\na,c,success_hac,0,0.6\na,b,success_hac,0,0.1\n"
                ),
                "line 5: a second point of `b` at 0 episodes".into(),
            ),
        ] {
            std::fs::write(&p, &text).unwrap();
            let e = read_references(&p).unwrap_err().to_string();
            assert!(e.contains(&want) && e.contains("r.csv"), "{text:?}: {e}");
        }
        assert!(read_references(&d.join("none.csv")).unwrap_err().to_string().contains("cannot read"));
        let _ = std::fs::remove_dir_all(&d);
    }
}
