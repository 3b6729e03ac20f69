//! What every `tetrahedralize` implementation shares: the no-op on tet
//! input, the target tet size from the requested hex size, and the state
//! after a tetrahedralizer has filled the surface.
//!
//! The hex size is what the user asks for (quantize's `edge_length` or
//! `hexes`), so a tetrahedralizer is told a tet edge derived from it:
//! [`TET_EDGE_PER_HEX_EDGE`] times the hex edge.

use std::sync::Arc;

use serde_json::{Value, json};

use polycube_mesh::{PreparedMesh, RawMesh, SurfaceMesh};

use crate::stage::{
    ParamSpec, ParamType, Params, RunContext, Stage, StageError, StageInfo, StageKind,
};
use crate::state::{PipelineState, model_report, surface_report};

/// Target hex count when neither a hex nor a tet size is given: quantize's
/// default, so the tets fit the hexes quantize will make.
pub const DEFAULT_HEXES: f64 = 3000.0;

/// The tet edge (of the volume bound) per hex edge. The shared models pair
/// about 1.3 tets with each hex at quantize's default and give sound fields
/// and hex meshes; a quality tetrahedralizer makes its tets about half the
/// volume bound on average, and the input surface's triangles set a floor,
/// so a bound from twice the hex edge lands at a few tets per hex: fine
/// enough for stage I, coarse enough to keep it fast (measured on
/// `models/bent_tube.stl`: 1.0 gave 200K tets and 87 s of rounding in a
/// debug build where 2.0 gives about 8K).
pub const TET_EDGE_PER_HEX_EDGE: f64 = 2.0;

/// The parameters [`tet_size`] reads; implementations may add their own.
pub const SIZE_PARAMS: [&str; 3] = ["edge_length", "hex_edge_length", "hexes"];

/// [`SIZE_PARAMS`] described, for a stage's declared list (at most one of them).
pub const SIZE_PARAMETERS: [ParamSpec; 3] = [
    ParamSpec::new(
        "edge_length",
        ParamType::Float,
        "from the hex size",
        "the target tet edge length",
    ),
    ParamSpec::new(
        "hex_edge_length",
        ParamType::Float,
        "from the volume",
        "the hex edge length the tets are sized for",
    ),
    ParamSpec::new(
        "hexes",
        ParamType::Float,
        "3000",
        "the hex count the tets are sized for",
    ),
];

/// The target tet size and where it came from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TetSize {
    /// Target tet edge length, model units.
    pub edge_length: f64,
    /// The volume of a regular tet with that edge: a tetrahedralizer's
    /// maximum volume constraint.
    pub max_volume: f64,
    /// `edge_length`, `hex_edge_length`, `hexes` or `default`.
    pub source: &'static str,
}

/// The target tet size for `surface` from `params`: `edge_length` (the tet
/// edge itself), `hex_edge_length` (the hex edge the user asked quantize
/// for) or `hexes` (a hex count, as quantize takes it), at most one;
/// default [`DEFAULT_HEXES`].
pub fn tet_size(surface: &SurfaceMesh, params: &Params) -> Result<TetSize, StageError> {
    let given: Vec<&str> = SIZE_PARAMS
        .iter()
        .copied()
        .filter(|k| params.0.contains_key(*k))
        .collect();
    if given.len() > 1 {
        return Err(StageError::invalid_parameter(format!(
            "give at most one of edge_length, hex_edge_length and hexes (got {})",
            given.join(", ")
        )));
    }
    let positive = |name: &str| -> Result<f64, StageError> {
        let v = params.f64(name, 0.0)?;
        if v > 0.0 {
            Ok(v)
        } else {
            Err(StageError::out_of_range(name, v, "must be positive"))
        }
    };
    let volume = surface.volume();
    if !(volume > 0.0) {
        return Err(StageError::precondition(format!(
            "the surface of {} encloses volume {volume}: nothing to fill",
            surface.name
        )));
    }
    let hex_edge = |hexes: f64| (volume / hexes).cbrt();
    let (edge_length, source) = match given.first().copied() {
        Some("edge_length") => (positive("edge_length")?, "edge_length"),
        Some("hex_edge_length") => (
            positive("hex_edge_length")? * TET_EDGE_PER_HEX_EDGE,
            "hex_edge_length",
        ),
        Some(_) => (
            hex_edge(positive("hexes")?) * TET_EDGE_PER_HEX_EDGE,
            "hexes",
        ),
        None => (hex_edge(DEFAULT_HEXES) * TET_EDGE_PER_HEX_EDGE, "default"),
    };
    // A bound on the tet count keeps a typo from filling the memory.
    let max_volume = edge_length.powi(3) / (6.0 * 2f64.sqrt());
    if volume / max_volume > 2.0e7 {
        return Err(StageError::invalid_parameter(format!(
            "tets of edge {edge_length:.3e} would need about {:.1e} tets to fill volume {volume:.3e}; ask for a coarser size",
            volume / max_volume
        )));
    }
    Ok(TetSize {
        edge_length,
        max_volume,
        source,
    })
}

/// The state of a tet input after `tetrahedralize` by `implementation`: the
/// same state with a `tetrahedralize` section saying nothing was done;
/// `None` for a surface input, which the implementation must fill.
pub fn pass_tet_input(state: &PipelineState, implementation: &str) -> Option<PipelineState> {
    if state.surface.is_some() {
        return None;
    }
    let mut next = state.clone();
    next.report.insert(
        "tetrahedralize".into(),
        json!({ "implementation": implementation, "input": "tets", "tets": state.mesh.mesh().tet_count() }),
    );
    Some(next)
}

/// The built-in `tetrahedralize` stage "tet-input": passes a tet input
/// through and refuses a surface, saying which plugin fills it. Filling
/// surfaces takes an existing tetrahedralizer (TetGen, under the AGPL), so
/// it lives in a plugin and the core keeps its licence.
pub struct TetInput;

impl Stage for TetInput {
    fn info(&self) -> StageInfo {
        StageInfo::builtin(
            StageKind::Tetrahedralize,
            "tet-input",
            env!("CARGO_PKG_VERSION"),
        )
    }

    /// The size parameters a tetrahedralizer takes, so one command line
    /// serves a tet input and a surface alike (a tet input ignores them).
    fn parameters(&self) -> Option<&'static [ParamSpec]> {
        Some(&SIZE_PARAMETERS)
    }

    fn run(
        &self,
        state: &PipelineState,
        _params: &Params,
        _ctx: &mut RunContext,
    ) -> Result<PipelineState, StageError> {
        pass_tet_input(state, "tet-input").ok_or_else(|| {
            StageError::precondition(format!(
                "{} is a surface: the built-in tetrahedralize (tet-input) only passes tet meshes through; \
                 load the tetgen plugin (cargo build --release -p polycube-plugin-tetgen, then plugins load or --plugin \
                 target/release/libpolycube_plugin_tetgen.so) and choose it (--use tetrahedralize=tetgen)",
                state.mesh.name
            ))
        })
    }
}

/// The state after a tetrahedralizer filled the surface of `state` with
/// `raw` (its tets, and its boundary triangles with the surface's
/// references): `raw` is validated and split like a loaded file, the
/// `model` section describes the new mesh (with the surface's figures under
/// `surface`), and the `tetrahedralize` section holds `section` plus counts.
pub fn filled(
    state: &PipelineState,
    raw: &RawMesh,
    section: Value,
) -> Result<PipelineState, StageError> {
    let surface = state.surface.as_ref().ok_or_else(|| {
        StageError::precondition("the input is a tet mesh: there is no surface to fill")
    })?;
    let mut raw = raw.clone();
    raw.source = surface.name.clone();
    let mesh = PreparedMesh::prepare(&raw)
        .map_err(|e| StageError::Failed(format!("the tetrahedralizer's mesh is not valid: {e}")))?;
    mesh.require_single_solid()
        .map_err(|e| StageError::Failed(format!("the tetrahedralizer's mesh: {e}")))?;
    let mut next = state.clone();
    let mut model = model_report(&mesh);
    model["surface"] = surface_report(surface);
    let mut section = section;
    if let Some(obj) = section.as_object_mut() {
        obj.insert("input".into(), json!("surface"));
        obj.insert("surface_triangles".into(), json!(surface.triangles.len()));
        obj.insert("tets".into(), json!(raw.tets.len()));
        obj.insert("vertices".into(), json!(raw.positions.len()));
        obj.insert("volume".into(), json!(mesh.mesh().volume()));
        obj.insert("surface_volume".into(), json!(surface.volume()));
    }
    next.mesh = Arc::new(mesh);
    next.report.insert("model".into(), model);
    next.report.insert("tetrahedralize".into(), section);
    Ok(next)
}

/// The `model` section a state's mesh and surface give, so a host can
/// rebuild it rather than trust a plugin's.
pub fn model_section(state: &PipelineState) -> Value {
    match &state.surface {
        Some(surface) if state.mesh.is_empty() => surface_report(surface),
        Some(surface) => {
            let mut model = model_report(&state.mesh);
            model["surface"] = surface_report(surface);
            model
        }
        None => model_report(&state.mesh),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stage::StageKind;

    fn cube_surface() -> Arc<SurfaceMesh> {
        let tets = polycube_mesh::TetMesh::from_raw(&RawMesh::unit_cube())
            .unwrap()
            .mesh;
        let raw = RawMesh {
            source: "cube.stl".into(),
            positions: tets.position_arrays(),
            triangles: tets.boundary_triangles(),
            ..RawMesh::default()
        };
        Arc::new(SurfaceMesh::from_raw(&raw).unwrap())
    }

    #[test]
    fn sizes_follow_the_hex_size() {
        let s = cube_surface();
        let d = tet_size(&s, &Params::default()).unwrap();
        assert_eq!(d.source, "default");
        assert!((d.edge_length - (1.0f64 / 3000.0).cbrt() * 2.0).abs() < 1e-12);
        let h = tet_size(&s, &Params::from_pairs([("hex_edge_length", "0.1")])).unwrap();
        assert!((h.edge_length - 0.2).abs() < 1e-12);
        assert!((h.max_volume - 0.008 / (6.0 * 2f64.sqrt())).abs() < 1e-15);
        let e = tet_size(&s, &Params::from_pairs([("edge_length", "0.1")])).unwrap();
        assert_eq!((e.edge_length, e.source), (0.1, "edge_length"));
        assert!(
            tet_size(
                &s,
                &Params::from_pairs([("edge_length", "0.1"), ("hexes", "9")])
            )
            .is_err()
        );
        assert!(tet_size(&s, &Params::from_pairs([("edge_length", "-1")])).is_err());
        assert!(tet_size(&s, &Params::from_pairs([("edge_length", "1e-5")])).is_err());
    }

    #[test]
    fn a_surface_state_needs_tetrahedralize_before_the_cut_and_gets_a_mesh_from_it() {
        let s = cube_surface();
        let state = PipelineState::new_surface(s.clone());
        assert!(state.mesh.is_empty());
        assert_eq!(state.report["model"]["surface_triangles"], 12);
        let e = crate::check_order(&state, StageKind::Cut).unwrap_err();
        assert!(e.to_string().contains("Tetrahedralize"), "{e}");
        assert!(crate::check_order(&state, StageKind::Tetrahedralize).is_ok());
        assert!(pass_tet_input(&state, "x").is_none());
        let next = filled(
            &state,
            &RawMesh::unit_cube(),
            json!({"implementation": "test"}),
        )
        .unwrap();
        assert_eq!(next.mesh.input_tets, 6);
        assert_eq!(next.report["tetrahedralize"]["tets"], 6);
        assert_eq!(next.report["model"]["surface"]["surface_triangles"], 12);
        assert_eq!(model_section(&next), next.report["model"]);
        assert!(crate::check_order(&next, StageKind::Cut).is_ok());
        // Running it again starts from the surface.
        let mut again = next.clone();
        again.invalidate_from(StageKind::Tetrahedralize);
        assert!(again.mesh.is_empty());
        let tet_state = PipelineState::new(next.mesh.clone());
        let passed = pass_tet_input(&tet_state, "x").unwrap();
        assert_eq!(passed.report["tetrahedralize"]["input"], "tets");
        assert!(filled(&tet_state, &RawMesh::unit_cube(), json!({})).is_err());
        let cancelled = std::sync::atomic::AtomicBool::new(false);
        let sink = |_| {};
        let mut cache = None;
        let mut ctx = RunContext::new(&cancelled, &sink, &mut cache);
        assert!(
            TetInput
                .run(&tet_state, &Params::default(), &mut ctx)
                .is_ok()
        );
        let e = TetInput
            .run(&state, &Params::default(), &mut ctx)
            .unwrap_err();
        assert!(e.to_string().contains("--use tetrahedralize=tetgen"), "{e}");
    }
}
