//! The comparison figure: fronts of several methods overlaid in the normalized objective plane
//! (`s = F / F(u_det)`), as a self-contained SVG (axes with ticks, one marker style per
//! method, the deterministic point, a legend). Written by hand: a scatter plot does not need a
//! plotting crate.

use std::fmt::Write;

/// One series of the figure.
pub struct Series<'a> {
    /// The method's name in the legend.
    pub label: &'a str,
    /// The method's front in normalized coordinates `s = F / F(u_det)`.
    pub points: &'a [[f64; 2]],
}

const COLORS: [&str; 6] = [
    "#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b",
];

/// "Nice" tick positions covering `[lo, hi]`.
fn ticks(lo: f64, hi: f64) -> Vec<f64> {
    let raw = (hi - lo) / 6.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let mut t = (lo / step).ceil() * step;
    let mut out = Vec::new();
    while t <= hi + 1e-12 * step {
        out.push(t);
        t += step;
    }
    out
}

/// SVG of the fronts with the deterministic point at `(1, 1)`.
pub fn fronts_svg(title: &str, series: &[Series], deterministic: [f64; 2]) -> String {
    let (w, h) = (760.0, 520.0);
    let (ml, mr, mt, mb) = (80.0, 200.0, 40.0, 60.0);
    let all = series
        .iter()
        .flat_map(|s| s.points.iter())
        .chain(std::iter::once(&deterministic));
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in all {
        x0 = x0.min(p[0]);
        x1 = x1.max(p[0]);
        y0 = y0.min(p[1]);
        y1 = y1.max(p[1]);
    }
    let (dx, dy) = ((x1 - x0).max(1e-9) * 0.05, (y1 - y0).max(1e-9) * 0.05);
    let (x0, x1, y0, y1) = (x0 - dx, x1 + dx, y0 - dy, y1 + dy);
    let px = |x: f64| ml + (x - x0) / (x1 - x0) * (w - ml - mr);
    let py = |y: f64| h - mb - (y - y0) / (y1 - y0) * (h - mt - mb);
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r#"<rect width="{w}" height="{h}" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<text x="{}" y="22" font-size="15" text-anchor="middle">{title}</text>"#,
        (ml + w - mr) / 2.0
    );
    let _ = writeln!(
        s,
        r#"<rect x="{ml}" y="{mt}" width="{}" height="{}" fill="none" stroke="black"/>"#,
        w - ml - mr,
        h - mt - mb
    );
    for t in ticks(x0, x1) {
        let x = px(t);
        let _ = writeln!(
            s,
            r##"<line x1="{x:.1}" y1="{}" x2="{x:.1}" y2="{mt}" stroke="#ddd"/><text x="{x:.1}" y="{}" text-anchor="middle">{t:.3}</text>"##,
            h - mb,
            h - mb + 16.0
        );
    }
    for t in ticks(y0, y1) {
        let y = py(t);
        let _ = writeln!(
            s,
            r##"<line x1="{ml}" y1="{y:.1}" x2="{}" y2="{y:.1}" stroke="#ddd"/><text x="{}" y="{:.1}" text-anchor="end">{t:.3}</text>"##,
            w - mr,
            ml - 6.0,
            y + 4.0
        );
    }
    let _ = writeln!(
        s,
        r#"<text x="{}" y="{}" text-anchor="middle">J1 / J1(u_det)  (control effort)</text>"#,
        (ml + w - mr) / 2.0,
        h - 18.0
    );
    let _ = writeln!(
        s,
        r#"<text x="18" y="{}" text-anchor="middle" transform="rotate(-90 18 {})">J2 / J2(u_det)  (mean squared miss)</text>"#,
        (mt + h - mb) / 2.0,
        (mt + h - mb) / 2.0
    );
    for (k, se) in series.iter().enumerate() {
        let c = COLORS[k % COLORS.len()];
        let mut pts: Vec<[f64; 2]> = se.points.to_vec();
        pts.sort_by(|a, b| a[0].total_cmp(&b[0]));
        for p in &pts {
            let (x, y) = (px(p[0]), py(p[1]));
            let _ = match k % 3 {
                0 => writeln!(
                    s,
                    r#"<circle cx="{x:.1}" cy="{y:.1}" r="3.5" fill="none" stroke="{c}"/>"#
                ),
                1 => writeln!(
                    s,
                    r#"<rect x="{:.1}" y="{:.1}" width="6" height="6" fill="none" stroke="{c}"/>"#,
                    x - 3.0,
                    y - 3.0
                ),
                _ => writeln!(
                    s,
                    r#"<path d="M{:.1},{:.1} l4,7 l-8,0 z" fill="none" stroke="{c}"/>"#,
                    x,
                    y - 4.0
                ),
            };
        }
        let ly = mt + 18.0 * k as f64 + 10.0;
        let lx = w - mr + 16.0;
        let _ = writeln!(
            s,
            r#"<circle cx="{lx}" cy="{ly}" r="4" fill="{c}"/><text x="{}" y="{}">{} ({} points)</text>"#,
            lx + 10.0,
            ly + 4.0,
            se.label,
            se.points.len()
        );
    }
    let (x, y) = (px(deterministic[0]), py(deterministic[1]));
    let ly = mt + 18.0 * series.len() as f64 + 10.0;
    let _ = writeln!(
        s,
        r#"<path d="M{:.1},{:.1} l8,8 M{:.1},{:.1} l-8,8" stroke="black" stroke-width="2"/><text x="{}" y="{}">deterministic DMOC</text>"#,
        x - 4.0,
        y - 4.0,
        x + 4.0,
        y - 4.0,
        w - mr + 26.0,
        ly + 4.0
    );
    let _ = writeln!(
        s,
        r#"<path d="M{:.1},{:.1} l8,8 M{:.1},{:.1} l-8,8" stroke="black" stroke-width="2"/>"#,
        w - mr + 12.0,
        ly - 4.0,
        w - mr + 20.0,
        ly - 4.0
    );
    s.push_str("</svg>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn svg_has_every_point_and_legend_entry() {
        let a = [[0.9, 1.2], [1.0, 0.8], [1.1, 0.5]];
        let b = [[0.95, 1.0], [1.05, 0.6]];
        let svg = fronts_svg(
            "test",
            &[
                Series {
                    label: "A",
                    points: &a,
                },
                Series {
                    label: "B",
                    points: &b,
                },
            ],
            [1.0, 1.0],
        );
        assert_eq!(svg.matches("<circle cx").count(), 3 + 2); // A's markers + 2 legend dots
        assert_eq!(svg.matches("<rect x=").count(), 1 + 2); // frame + B's markers
        assert!(svg.contains("A (3 points)") && svg.contains("B (2 points)"));
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert_eq!(
            ticks(0.0, 1.0),
            vec![0.0, 0.2, 0.4, 0.6000000000000001, 0.8, 1.0]
        );
    }
}
