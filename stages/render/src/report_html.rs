//! `report.html`: one self-contained page (pictures inline as data URIs)
//! with the three renders, the quality histograms and the report's key
//! figures side by side, so a remote user gets it as one file.

use polycube_hexex::{hex_quality, histogram_svg};
use polycube_mesh::HexMesh;
use serde_json::Value;

/// Standard base64 (RFC 4648), for the data URIs.
pub fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(ALPHABET[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A figure of the report as text, or a dash when it is missing.
fn figure(report: &Value, path: &[&str]) -> String {
    let mut v = report;
    for k in path {
        v = &v[*k];
    }
    match v {
        Value::Number(n) => match n.as_f64() {
            Some(x) if x.fract() != 0.0 => format!("{x:.4}"),
            _ => n.to_string(),
        },
        Value::Bool(b) => b.to_string(),
        Value::String(s) => escape(s),
        _ => "-".into(),
    }
}

/// The page: `name` in the title, the PNGs (title, bytes) that exist, the
/// quality histograms of `hex` (the paper's Fig. 13) when there is one, and
/// figures from `report`.
pub fn report_html(
    name: &str,
    pictures: &[(&str, Vec<u8>)],
    hex: Option<&HexMesh>,
    report: &Value,
) -> String {
    let histogram_svg = hex.map(|h| histogram_svg(&hex_quality(h)));
    let rows: [(&str, &[&str]); 16] = [
        ("input tets", &["model", "tets"]),
        ("tets after split", &["model", "tets_after_split"]),
        ("genus", &["model", "genus"]),
        (
            "surface triangles",
            &["tetrahedralize", "surface_triangles"],
        ),
        ("tetrahedralizer", &["tetrahedralize", "implementation"]),
        ("patches", &["labeling", "patches"]),
        ("corners", &["labeling", "corners"]),
        ("inverted tets after repair", &["repair", "inverted_after"]),
        ("hexes", &["hex", "hexes"]),
        ("min scaled Jacobian", &["hex", "min_scaled_jacobian"]),
        ("mean scaled Jacobian", &["hex", "mean_scaled_jacobian"]),
        ("Hausdorff (relative)", &["hex", "hausdorff_rel"]),
        ("volume ratio", &["hex", "volume_ratio"]),
        ("closed manifold", &["hex", "closed_manifold"]),
        (
            "boundary patches named",
            &["hex", "boundary_patches", "patches"],
        ),
        ("total time (s)", &["timings_s", "total"]),
    ];
    let mut html = format!(
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>polycube: {n}</title>\n<style>\
         body{{font-family:sans-serif;margin:1.5em;color:#222}} .row{{display:flex;flex-wrap:wrap;gap:1em}}\
         figure{{margin:0}} img{{border:1px solid #ddd;max-width:100%}} td{{padding:2px 10px}} td:last-child{{text-align:right}}\
         </style></head><body>\n<h1>{n}</h1>\n<div class=\"row\">\n",
        n = escape(name)
    );
    for (title, png) in pictures {
        html += &format!(
            "<figure><img alt=\"{t}\" src=\"data:image/png;base64,{}\"><figcaption>{t}</figcaption></figure>\n",
            base64(png),
            t = escape(title)
        );
    }
    html += "</div>\n<div class=\"row\">\n<table>\n";
    for (label, path) in rows {
        html += &format!(
            "<tr><td>{label}</td><td>{}</td></tr>\n",
            figure(report, path)
        );
    }
    html += "</table>\n";
    if let Some(svg) = &histogram_svg {
        html += &format!("<div>{svg}</div>\n");
    }
    html += "</div>\n</body></html>\n";
    html
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_the_rfc_examples() {
        for (plain, coded) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(plain.as_bytes()), coded);
        }
    }

    #[test]
    fn the_page_holds_pictures_figures_and_histograms() {
        let report =
            serde_json::json!({"model": {"tets": 4200}, "hex": {"min_scaled_jacobian": 0.8125}});
        let cube = HexMesh::new(
            (0..8)
                .map(|i| {
                    polycube_mesh::Vec3::new((i & 1) as f64, ((i >> 1) & 1) as f64, (i >> 2) as f64)
                })
                .collect(),
            vec![[0, 1, 3, 2, 4, 5, 7, 6]],
        );
        let html = report_html("a<b", &[("hex mesh", vec![1, 2, 3])], Some(&cube), &report);
        assert!(html.contains("<h1>a&lt;b</h1>"));
        assert!(html.contains("data:image/png;base64,AQID"));
        assert!(html.contains("<td>input tets</td><td>4200</td>"));
        assert!(html.contains("<td>min scaled Jacobian</td><td>0.8125</td>"));
        assert!(html.contains("<td>hexes</td><td>-</td>"));
        assert!(html.contains("<svg"));
        assert!(!report_html("x", &[], None, &report).contains("<svg"));
    }
}
