//! Whether the hex mesh a pipeline made is valid, with the reasons when it
//! is not: the one judgement `polycube run`, RunPipeline and the report
//! share, so a mesh a solver cannot use is never reported as a success.
//!
//! Valid means, for the mesh as written (the `hex` section: after
//! `improve_hex` when it ran):
//! a closed manifold boundary; every hex of scaled Jacobian strictly above
//! zero (a hex at zero is degenerate for a solver); the volume within
//! [`VOLUME_TOLERANCE`] of the input's; the two-sided Hausdorff distance to
//! the input boundary within [`HAUSDORFF_TOLERANCE`] of the bounding-box
//! diagonal; no tet left inverted by the repair; no collapsed patch. It also
//! says which labels the mesh was made from, so a fallback is never silent.

use std::collections::BTreeMap;

use serde_json::{Value, json};

/// Largest relative difference of the hex mesh's volume from the input's.
/// Chord error alone stays well under it on the shared models at the
/// default size (0.1-1.2%); beyond it, part of the solid is missing.
pub const VOLUME_TOLERANCE: f64 = 0.02;

/// Largest two-sided Hausdorff distance from the input boundary, relative to
/// the bounding-box diagonal: half a hex at the default size is 1-2%, so a
/// mesh beyond it has lost or misplaced a feature, not just rounded it.
pub const HAUSDORFF_TOLERANCE: f64 = 0.02;

/// The judgement of a report.
#[derive(Debug, Clone, PartialEq)]
pub struct Verdict {
    /// Every condition holds.
    pub valid: bool,
    /// Each condition that does not hold, in words with its figure.
    pub reasons: Vec<String>,
    /// Where the labels came from: `intrinsic`, or the fallback's name.
    pub labels: String,
}

impl Verdict {
    /// The `verdict` report section.
    pub fn to_json(&self) -> Value {
        json!({
            "valid": self.valid,
            "reasons": self.reasons,
            "labels": self.labels,
        })
    }

    /// One line for a terminal: `valid` or `invalid: reason; reason`, with
    /// the labels' source when it was a fallback.
    pub fn line(&self) -> String {
        let mut s = if self.valid {
            "verdict: valid".to_string()
        } else {
            format!("verdict: invalid: {}", self.reasons.join("; "))
        };
        if self.labels != "intrinsic" {
            s.push_str(&format!(" (labels: {})", self.labels));
        }
        s
    }

    /// A failed pipeline: the stage that could not give a usable result.
    pub fn failed(report: &BTreeMap<String, Value>, reason: String) -> Self {
        Verdict {
            valid: false,
            reasons: vec![reason],
            labels: labels_of(report),
        }
    }
}

fn labels_of(report: &BTreeMap<String, Value>) -> String {
    let implementation = report
        .get("labeling")
        .and_then(|l| l["implementation"].as_str())
        .unwrap_or("");
    let chosen = report
        .get("alignment")
        .and_then(|a| a["realizability"]["labels"].as_str())
        .unwrap_or("input");
    match (chosen, implementation) {
        ("input", "successive" | "") => "intrinsic".into(),
        ("input", other) => other.into(),
        (fallback, _) => format!("{fallback} fallback"),
    }
}

/// How often a pipeline quantizes again at a finer size before it gives up.
pub const MAX_REFINEMENTS: usize = 2;

/// Hex count factor of each refinement: edges 1.36 times shorter, enough to
/// give a thin part one more layer and halve the chord error.
pub const REFINEMENT_FACTOR: f64 = 2.5;

/// Parameters for quantizing again at a finer size, after `done`
/// refinements, when the mesh of `report` is invalid (or a stage after
/// quantization found its result unusable: `failed`) and the user left the
/// size to the default (`quantize` holds the user's quantize parameters).
/// Most invalid meshes of the default size are too coarse somewhere: a
/// wall one hex thick that the repair cannot untangle, a curved part whose
/// chord error exceeds the Hausdorff tolerance.
pub fn refinement(
    report: &BTreeMap<String, Value>,
    failed: bool,
    quantize: &crate::Params,
    done: usize,
) -> Option<crate::Params> {
    const SIZE_PARAMS: [&str; 3] = ["scale", "edge_length", "hexes"];
    if done >= MAX_REFINEMENTS || SIZE_PARAMS.iter().any(|k| quantize.0.contains_key(*k)) {
        return None;
    }
    if !failed && verdict(report).is_none_or(|v| v.valid) {
        return None;
    }
    let target = report.get("quantization")?["target_hexes"].as_f64()?;
    let mut params = quantize.clone();
    params.0.insert(
        "hexes".into(),
        format!("{:.0}", (target * REFINEMENT_FACTOR).round()),
    );
    Some(params)
}

/// The verdict of a report holding a hex mesh, `None` before extraction.
pub fn verdict(report: &BTreeMap<String, Value>) -> Option<Verdict> {
    // `hex` describes the mesh as written, after improve_hex when it ran.
    let hex = report.get("hex")?;
    let (closed, min_sj, volume, hausdorff) = (
        hex["closed_manifold"].as_bool(),
        hex["scaled_jacobian"]["min"].as_f64(),
        hex["volume_ratio"].as_f64(),
        hex["hausdorff_rel"].as_f64(),
    );
    let mut reasons = Vec::new();
    if closed != Some(true) {
        reasons.push("the hex mesh's boundary is not a closed manifold".to_string());
    }
    match min_sj {
        Some(m) if m > 0.0 => {}
        Some(m) => reasons.push(format!(
            "a hex has scaled Jacobian {m:.3} (every hex must be above 0)"
        )),
        None => reasons.push("the hex mesh has no hexes".to_string()),
    }
    match volume {
        Some(v) if (v - 1.0).abs() <= VOLUME_TOLERANCE => {}
        Some(v) => reasons.push(format!(
            "the hex mesh has {:.1}% of the input's volume (within {:.0}% required)",
            100.0 * v,
            100.0 * VOLUME_TOLERANCE
        )),
        None => reasons.push("the hex mesh's volume is unknown".to_string()),
    }
    match hausdorff {
        Some(h) if h <= HAUSDORFF_TOLERANCE => {}
        Some(h) => reasons.push(format!(
            "the hex boundary is {:.1}% of the diagonal from the input's (at most {:.0}%)",
            100.0 * h,
            100.0 * HAUSDORFF_TOLERANCE
        )),
        None => reasons.push("the Hausdorff distance is unknown".to_string()),
    }
    if let Some(n) = report
        .get("repair")
        .and_then(|r| r["inverted_after"].as_u64())
        .filter(|&n| n > 0)
    {
        reasons.push(format!("{n} tets stayed inverted after repair"));
    }
    if let Some(n) = report
        .get("quantization")
        .and_then(|q| q["collapsed_patches"].as_u64())
        .filter(|&n| n > 0)
    {
        reasons.push(format!("{n} patches collapsed in quantization"));
    }
    Some(Verdict {
        valid: reasons.is_empty(),
        reasons,
        labels: labels_of(report),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report(hex: Value) -> BTreeMap<String, Value> {
        let mut r = BTreeMap::new();
        r.insert("labeling".into(), json!({"implementation": "successive"}));
        r.insert("repair".into(), json!({"inverted_after": 0}));
        r.insert("quantization".into(), json!({"collapsed_patches": 0}));
        // Stale figures elsewhere are not read: `hex` is the written mesh.
        r.insert("extraction".into(), json!({"closed_manifold": false}));
        r.insert(
            "improve_hex".into(),
            json!({"final": {"min_scaled_jacobian": -1.0}}),
        );
        r.insert("hex".into(), hex);
        r
    }

    fn good() -> Value {
        json!({"closed_manifold": true, "scaled_jacobian": {"min": 0.4}, "volume_ratio": 0.995, "hausdorff_rel": 0.01})
    }

    #[test]
    fn a_good_mesh_is_valid_and_each_failure_is_named() {
        let v = verdict(&report(good())).unwrap();
        assert!(v.valid, "{:?}", v.reasons);
        assert_eq!(v.labels, "intrinsic");
        assert_eq!(v.line(), "verdict: valid");
        for (key, value, words) in [
            ("closed_manifold", json!(false), "closed manifold"),
            (
                "scaled_jacobian",
                json!({"min": 0.0}),
                "scaled Jacobian 0.000",
            ),
            ("volume_ratio", json!(0.97), "97.0%"),
            ("hausdorff_rel", json!(0.021), "2.1%"),
        ] {
            let mut f = good();
            f[key] = value;
            let v = verdict(&report(f)).unwrap();
            assert!(!v.valid);
            assert_eq!(v.reasons.len(), 1, "{:?}", v.reasons);
            assert!(v.reasons[0].contains(words), "{}", v.reasons[0]);
            assert!(v.line().starts_with("verdict: invalid: "));
        }
    }

    #[test]
    fn an_invalid_mesh_of_the_default_size_is_refined_twice_at_most() {
        let mut bad = good();
        bad["hausdorff_rel"] = json!(0.03);
        let mut r = report(bad);
        r.insert(
            "quantization".into(),
            json!({"target_hexes": 3000.0, "collapsed_patches": 0}),
        );
        let none = crate::Params::default();
        let p = refinement(&r, false, &none, 0).unwrap();
        assert_eq!(p.0["hexes"], "7500");
        assert!(refinement(&r, false, &none, MAX_REFINEMENTS).is_none());
        // The user chose a size: theirs stands.
        let chosen = crate::Params::from_pairs([("hexes", "500")]);
        assert!(refinement(&r, false, &chosen, 0).is_none());
        // A valid mesh is kept; a failed stage is retried.
        let ok = report(good());
        let mut ok_q = ok.clone();
        ok_q.insert("quantization".into(), json!({"target_hexes": 3000.0}));
        assert!(refinement(&ok_q, false, &none, 0).is_none());
        assert!(refinement(&ok_q, true, &none, 0).is_some());
    }

    #[test]
    fn inverted_tets_collapsed_patches_and_a_fallback_are_reported() {
        let mut r = report(good());
        r.insert("repair".into(), json!({"inverted_after": 3}));
        r.insert("quantization".into(), json!({"collapsed_patches": 1}));
        r.insert(
            "alignment".into(),
            json!({"realizability": {"labels": "extrinsic"}}),
        );
        let v = verdict(&r).unwrap();
        assert_eq!(v.reasons.len(), 2);
        assert_eq!(v.labels, "extrinsic fallback");
        assert!(v.line().ends_with("(labels: extrinsic fallback)"));
        assert!(verdict(&BTreeMap::new()).is_none());
    }
}
