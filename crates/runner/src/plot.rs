//! A dependency-free SVG picture of a run's learning curve (`curve.svg` in the run folder).

use crate::metrics::{MetricsRow, SUCCESS_FINAL_L2, SUCCESS_HAC};

const W: f64 = 640.0;
const H: f64 = 400.0;
const L: f64 = 60.0;
const R: f64 = 20.0;
const T: f64 = 40.0;
const B: f64 = 50.0;

/// Greedy success (HAC's and final-L2) against training episodes, as an SVG document.
pub fn curve_svg(rows: &[MetricsRow], title: &str) -> String {
    let max_x = rows.iter().map(|r| r.train_episodes).max().unwrap_or(0).max(1) as f64;
    let px = |x: f64| L + (W - L - R) * x / max_x;
    let py = |y: f64| T + (H - T - B) * (1.0 - y.clamp(0.0, 1.0));
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{W}\" height=\"{H}\" viewBox=\"0 0 {W} {H}\" \
         font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n\
         <text x=\"{}\" y=\"22\" text-anchor=\"middle\" font-size=\"14\">{}</text>\n",
        W / 2.0,
        escape(title)
    );
    for k in 0..=4 {
        let y = k as f64 / 4.0;
        let (yy, xr, xl, yt) = (py(y), W - R, L - 6.0, py(y) + 4.0);
        s += &format!(
            "<line x1=\"{L}\" x2=\"{xr}\" y1=\"{yy:.1}\" y2=\"{yy:.1}\" stroke=\"#ddd\"/><text x=\"{xl}\" \
             y=\"{yt:.1}\" text-anchor=\"end\">{y:.2}</text>\n"
        );
    }
    for k in 0..=5 {
        let x = max_x * k as f64 / 5.0;
        s += &format!("<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{:.0}</text>\n", px(x), H - B + 18.0, x);
    }
    s += &format!(
        "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">training episodes</text>\n\
         <text x=\"16\" y=\"{:.1}\" text-anchor=\"middle\" transform=\"rotate(-90 16 {:.1})\">greedy success</text>\n",
        (L + W - R) / 2.0,
        H - 12.0,
        H / 2.0,
        H / 2.0
    );
    for (i, (column, color)) in [(SUCCESS_HAC, "#1f77b4"), (SUCCESS_FINAL_L2, "#ff7f0e")].into_iter().enumerate() {
        let name = column.name;
        let pts: Vec<String> =
            rows.iter().map(|r| format!("{:.1},{:.1}", px(r.train_episodes as f64), py((column.get)(r)))).collect();
        s += &format!("<polyline fill=\"none\" stroke=\"{color}\" stroke-width=\"2\" points=\"{}\"/>\n", pts.join(" "));
        let ly = T + 14.0 + 16.0 * i as f64;
        s += &format!(
            "<line x1=\"{:.1}\" x2=\"{:.1}\" y1=\"{ly:.1}\" y2=\"{ly:.1}\" stroke=\"{color}\" stroke-width=\"2\"/>\
             <text x=\"{:.1}\" y=\"{:.1}\">{name}</text>\n",
            L + 10.0,
            L + 30.0,
            L + 36.0,
            ly + 4.0
        );
    }
    s += "</svg>\n";
    s
}

fn escape(t: &str) -> String {
    t.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::EvalResult;

    #[test]
    fn draws_one_point_per_row_for_each_series() {
        let rows: Vec<MetricsRow> = (0..4)
            .map(|i| MetricsRow {
                train_episodes: 10 * i,
                env_steps: 0,
                wall_s: 0.0,
                eval: EvalResult {
                    success_hac: i as f64 / 4.0,
                    success_final_l2: 0.5,
                    mean_return: 0.0,
                    mean_steps: 0.0,
                    ..Default::default()
                },
                train_success: 0.0,
                levels: vec![],
            })
            .collect();
        let svg = curve_svg(&rows, "a <b>");
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert!(svg.contains("a &lt;b&gt;"));
        let polys: Vec<&str> = svg.lines().filter(|l| l.starts_with("<polyline")).collect();
        assert_eq!(polys.len(), 2);
        for p in polys {
            let pts = p.split("points=\"").nth(1).unwrap().trim_end_matches("\"/>");
            assert_eq!(pts.split(' ').count(), 4);
        }
        // success 0 at episode 0 is the bottom-left corner of the plot area.
        assert!(svg.contains(&format!("{:.1},{:.1}", L, H - B)));
    }
}
