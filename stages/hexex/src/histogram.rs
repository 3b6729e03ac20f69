//! Log-scale histograms of the three hex measures, as the paper's Fig. 13
//! shows them: counts per bin on a logarithmic axis, so the few bad hexes
//! stay visible next to the many good ones.

use std::fmt::Write;

use serde_json::{Value, json};

use crate::quality_report::HexQuality;

/// Bins over [-1, 1], each 0.025 wide; shape and stretch use the upper half.
pub const BINS: usize = 80;

/// The colours of scaled Jacobian, shape and stretch.
const COLOURS: [&str; 3] = ["#1f77b4", "#ff7f0e", "#2ca02c"];
const NAMES: [&str; 3] = ["scaled Jacobian", "shape", "stretch"];

/// Counts of `values` in `bins` equal bins over [lo, hi]; values outside are
/// counted in the first or last bin, NaN is skipped.
pub fn histogram(values: &[f64], lo: f64, hi: f64, bins: usize) -> Vec<usize> {
    let mut counts = vec![0; bins];
    if bins == 0 {
        return counts;
    }
    for &v in values.iter().filter(|v| !v.is_nan()) {
        let b = ((v - lo) / (hi - lo) * bins as f64).floor();
        counts[(b.max(0.0) as usize).min(bins - 1)] += 1;
    }
    counts
}

/// The three histograms over [-1, 1], for the report.
pub fn histogram_json(q: &HexQuality) -> Value {
    json!({
        "range": [-1.0, 1.0],
        "bins": BINS,
        "scaled_jacobian": histogram(&q.scaled_jacobian, -1.0, 1.0, BINS),
        "shape": histogram(&q.shape, -1.0, 1.0, BINS),
        "stretch": histogram(&q.stretch, -1.0, 1.0, BINS),
    })
}

/// An SVG picture of the three histograms over [-1, 1] (overlaid translucent
/// step outlines, counts on a log axis), like the paper's Fig. 13.
pub fn histogram_svg(q: &HexQuality) -> String {
    histogram_svg_of_counts(
        &[&q.scaled_jacobian, &q.shape, &q.stretch].map(|v| histogram(v, -1.0, 1.0, BINS)),
    )
}

/// [`histogram_svg_of_counts`] of a report section's `histogram` (the
/// report's `extraction` or `hex`), `None` when it holds no [`BINS`] counts
/// of each measure.
pub fn histogram_svg_of_section(section: &Value) -> Option<String> {
    let counts = |key: &str| -> Option<Vec<usize>> {
        let values = section.get("histogram")?.get(key)?.as_array()?;
        let counts: Option<Vec<usize>> = values
            .iter()
            .map(|v| v.as_u64().and_then(|c| usize::try_from(c).ok()))
            .collect();
        counts.filter(|c| c.len() == BINS)
    };
    Some(histogram_svg_of_counts(&[
        counts("scaled_jacobian")?,
        counts("shape")?,
        counts("stretch")?,
    ]))
}

/// [`histogram_svg`] from the counts of scaled Jacobian, shape and stretch in
/// [`BINS`] bins over [-1, 1], as the report's `histogram` holds them: a
/// picture of a mesh that is no longer at hand (the raw hex mesh). Hexes
/// with negative scaled Jacobian are exactly those in the lower half.
pub fn histogram_svg_of_counts(series: &[Vec<usize>; 3]) -> String {
    let n: usize = series[0].iter().sum();
    let negative: usize = series[0].iter().take(BINS / 2).sum();
    let max_count = series.iter().flatten().copied().max().unwrap_or(0).max(1);
    let decades = (max_count as f64).log10().ceil().max(1.0);
    let (width, height) = (760.0, 400.0);
    let (left, right, top, bottom) = (70.0, 20.0, 50.0, 50.0);
    let (pw, ph) = (width - left - right, height - top - bottom);
    // Counts of 1 must show, so the axis starts half a count low.
    let y_floor = 0.5f64.log10();
    let y = |count: f64| top + ph * (1.0 - (count.log10() - y_floor) / (decades - y_floor));
    let x = |v: f64| left + pw * (v + 1.0) / 2.0;

    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" viewBox="0 0 {width} {height}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(
        s,
        r#"<rect width="{width}" height="{height}" fill="white"/>"#
    );
    let percent = if n > 0 {
        100.0 * negative as f64 / n as f64
    } else {
        0.0
    };
    let _ = writeln!(
        s,
        r#"<text x="{left}" y="24" font-size="14">{n} hexes; scaled Jacobian &lt; 0: {negative} ({percent:.3}%)</text>"#
    );
    for d in 0..=decades as i32 {
        let yy = y(10f64.powi(d));
        let _ = writeln!(
            s,
            r##"<line x1="{left}" y1="{yy:.1}" x2="{:.1}" y2="{yy:.1}" stroke="#ddd"/><text x="{:.1}" y="{:.1}" text-anchor="end">1e{d}</text>"##,
            left + pw,
            left - 6.0,
            yy + 4.0
        );
    }
    for i in 0..=8 {
        let v = -1.0 + 0.25 * i as f64;
        let xx = x(v);
        let _ = writeln!(
            s,
            r#"<line x1="{xx:.1}" y1="{:.1}" x2="{xx:.1}" y2="{:.1}" stroke="black"/><text x="{xx:.1}" y="{:.1}" text-anchor="middle">{v}</text>"#,
            top + ph,
            top + ph + 5.0,
            top + ph + 20.0
        );
    }
    let bin_width = pw / BINS as f64;
    let baseline = top + ph;
    for (m, counts) in series.iter().enumerate() {
        let mut d = format!("M{left:.2} {baseline:.2}");
        for (b, &c) in counts.iter().enumerate() {
            let yy = if c > 0 { y(c as f64) } else { baseline };
            let x0 = left + bin_width * b as f64;
            let _ = write!(d, " L{x0:.2} {yy:.2} L{:.2} {yy:.2}", x0 + bin_width);
        }
        let _ = write!(d, " L{:.2} {baseline:.2} Z", left + pw);
        let total: usize = counts.iter().sum();
        let _ = writeln!(
            s,
            r#"<path d="{d}" fill="{c}" fill-opacity="0.25" stroke="{c}" stroke-width="1.5"><title>{}: {total} hexes</title></path>"#,
            NAMES[m],
            c = COLOURS[m]
        );
    }
    let _ = writeln!(
        s,
        r##"<line x1="{:.1}" y1="{top}" x2="{:.1}" y2="{:.1}" stroke="#888" stroke-dasharray="4 3"/>"##,
        x(0.0),
        x(0.0),
        top + ph
    );
    let _ = writeln!(
        s,
        r#"<rect x="{left}" y="{top}" width="{pw}" height="{ph}" fill="none" stroke="black"/>"#
    );
    let _ = writeln!(
        s,
        r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">measure value</text><text x="16" y="{:.1}" transform="rotate(-90 16 {:.1})" text-anchor="middle">hexes per bin (log)</text>"#,
        left + pw / 2.0,
        height - 12.0,
        top + ph / 2.0,
        top + ph / 2.0
    );
    for (m, name) in NAMES.iter().enumerate() {
        let ly = top + 16.0 + 18.0 * m as f64;
        let _ = writeln!(
            s,
            r#"<rect x="{:.1}" y="{:.1}" width="12" height="12" fill="{}"/><text x="{:.1}" y="{:.1}">{name}</text>"#,
            left + 12.0,
            ly - 10.0,
            COLOURS[m],
            left + 30.0,
            ly
        );
    }
    s.push_str("</svg>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_fall_in_their_bins_and_the_ends_are_closed() {
        let counts = histogram(
            &[-1.0, -0.99, 0.0, 0.024, 0.06, 1.0, 2.0, f64::NAN],
            -1.0,
            1.0,
            40,
        );
        assert_eq!(counts[0], 2);
        assert_eq!(counts[20], 2);
        assert_eq!(counts[21], 1);
        assert_eq!(counts[39], 2);
        assert_eq!(histogram(&[0.99, 1.0], -1.0, 1.0, BINS)[BINS - 1], 2);
        assert_eq!(counts.iter().sum::<usize>(), 7);
    }

    #[test]
    fn the_picture_has_one_outline_per_measure_and_names_the_negative_hexes() {
        let q = HexQuality {
            scaled_jacobian: vec![1.0, 1.0, -0.5],
            shape: vec![1.0, 1.0, 0.0],
            stretch: vec![0.9, 0.9, 0.2],
        };
        let svg = histogram_svg(&q);
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert_eq!(svg.matches("<path").count(), 3);
        assert_eq!(svg.matches(": 3 hexes</title>").count(), 3);
        assert!(svg.contains("3 hexes; scaled Jacobian &lt; 0: 1 (33.333%)"));
        // Log axis: two counts make the tallest bin, one decade is drawn.
        assert!(svg.contains(">1e1</text>") && !svg.contains(">1e2</text>"));
        // The same picture from the counts the report keeps.
        let json = histogram_json(&q);
        let counts = ["scaled_jacobian", "shape", "stretch"].map(|k| {
            json[k]
                .as_array()
                .unwrap()
                .iter()
                .map(|c| c.as_u64().unwrap() as usize)
                .collect::<Vec<_>>()
        });
        assert_eq!(histogram_svg_of_counts(&counts), svg);
        let section = json!({ "histogram": json });
        assert_eq!(histogram_svg_of_section(&section).as_deref(), Some(&*svg));
        assert!(histogram_svg_of_section(&json!({"histogram": {"shape": [1]}})).is_none());
    }
}
