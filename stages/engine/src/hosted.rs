//! What the host adds to a loaded implementation's result. A plugin's
//! `improve_hex` cannot measure its mesh the way extraction does (the
//! quality report lives in `polycube-hexex`, above the plugin ABI), so the
//! host writes the `hex` section of the mesh it returned: the report's
//! `hex` then describes the mesh as written whichever implementation ran.

use std::sync::Arc;

use polycube_pipeline::{
    Origin, ParamSpec, Params, PipelineState, RunContext, Stage, StageError, StageInfo, StageKind,
};

/// `stage` as the daemon runs it: a loaded `improve_hex` wrapped so its
/// result gets the `hex` section of its mesh; anything else unchanged (the
/// built-in `improve_hex` writes that section itself).
pub fn hosted(stage: Arc<dyn Stage>) -> Arc<dyn Stage> {
    let info = stage.info();
    if info.kind == StageKind::ImproveHex && info.origin != Origin::Builtin {
        Arc::new(ReportsHex(stage))
    } else {
        stage
    }
}

/// An `improve_hex` implementation whose result's `hex` section the host writes.
struct ReportsHex(Arc<dyn Stage>);

impl Stage for ReportsHex {
    fn info(&self) -> StageInfo {
        self.0.info()
    }

    fn parameters(&self) -> Option<&'static [ParamSpec]> {
        self.0.parameters()
    }

    fn run(
        &self,
        state: &PipelineState,
        params: &Params,
        ctx: &mut RunContext,
    ) -> Result<PipelineState, StageError> {
        let mut next = self.0.run(state, params, ctx)?;
        report_written_hex(state, &mut next);
        Ok(next)
    }
}

/// Sets `next`'s `hex` section to describe `next.hex`, the mesh an
/// `improve_hex` run on `input` returned. A mesh passed through unchanged
/// keeps the section it had (the extraction's), so only a changed mesh is
/// measured.
pub fn report_written_hex(input: &PipelineState, next: &mut PipelineState) {
    let Some(hex) = next.hex.clone() else {
        next.report.remove("hex");
        return;
    };
    let unchanged = input.hex.as_deref() == Some(hex.as_ref());
    let section = match input.report.get("hex") {
        Some(section) if unchanged => section.clone(),
        _ => polycube_hexex::hex_section(&hex, next.mesh.mesh(), next.report.get("extraction")).0,
    };
    next.report.insert("hex".into(), section);
}

#[cfg(test)]
mod tests {
    use std::sync::atomic::AtomicBool;

    use polycube_pipeline::{Progress, StageCache, run_stage};

    use super::*;

    /// An improve_hex that says it was loaded: it moves the first vertex of
    /// the hex mesh by `shift` and, like any plugin, writes no `hex` section.
    struct Loaded(f64);

    impl Stage for Loaded {
        fn info(&self) -> StageInfo {
            StageInfo {
                kind: StageKind::ImproveHex,
                name: "shift-one-vertex".into(),
                version: "0".into(),
                origin: Origin::Plugin("libtest.so".into()),
            }
        }

        fn parameters(&self) -> Option<&'static [ParamSpec]> {
            None
        }

        fn run(
            &self,
            state: &PipelineState,
            _params: &Params,
            _ctx: &mut RunContext,
        ) -> Result<PipelineState, StageError> {
            let mut hex = state
                .hex
                .as_deref()
                .cloned()
                .ok_or_else(|| StageError::precondition("no hex mesh"))?;
            hex.positions[0].x += self.0;
            let mut next = state.clone();
            next.hex = Some(Arc::new(hex));
            next.report
                .insert("improve_hex".into(), serde_json::json!({"by": "plugin"}));
            Ok(next)
        }
    }

    fn run(stage: &dyn Stage, state: &PipelineState) -> PipelineState {
        let cancelled = AtomicBool::new(false);
        let sink = |_: Progress| {};
        let mut cache: StageCache = None;
        let mut ctx = RunContext::new(&cancelled, &sink, &mut cache);
        run_stage(stage, state, &Params::default(), &mut ctx).expect("the stage runs")
    }

    #[test]
    fn a_loaded_improve_hex_gets_the_hex_section_of_the_mesh_it_returned() {
        let Some(mesh) = polycube_testkit::prepared_model("cube.mesh") else {
            return;
        };
        let cut = polycube_cut::compute_cut(mesh.mesh()).expect("the cube cuts");
        let map = polycube_testkit::synthetic::map_of_positions(mesh.mesh(), &cut, |p| 4.0 * p);
        let mut state = PipelineState::new(mesh.clone());
        state.cut = Some(Arc::new(cut));
        state.transitions = Some(Vec::new());
        state.map = Some(map);
        state.map_stage = Some(StageKind::Quantize);
        for kind in StageKind::ALL
            .into_iter()
            .filter(|k| (StageKind::Cut..=StageKind::Quantize).contains(k))
        {
            state.history.push((kind, "test".into()));
        }
        let extracted = run(&polycube_hexex::ExtractHex, &state);
        let extraction = extracted.report["extraction"].clone();
        assert_eq!(extracted.report["hex"], extraction);

        let moved = run(hosted(Arc::new(Loaded(0.1))).as_ref(), &extracted);
        let hex = moved.hex.as_deref().expect("a hex mesh");
        let fresh = polycube_hexex::quality_report(hex, mesh.mesh()).to_json();
        let section = &moved.report["hex"];
        for key in ["scaled_jacobian", "shape", "volume_ratio", "hausdorff_rel"] {
            assert_eq!(section[key], fresh[key], "hex.{key}");
        }
        assert_ne!(section["scaled_jacobian"], extraction["scaled_jacobian"]);
        assert_eq!(moved.report["extraction"], extraction);
        assert_eq!(moved.report["improve_hex"]["by"], "plugin");
        // The verdict is judged on the mesh as written.
        let verdict = polycube_pipeline::verdict::verdict(&moved.report).expect("a verdict");
        assert_eq!(moved.report["verdict"], verdict.to_json());

        // Passed through unchanged: nothing measured, the extraction's section.
        let same = run(hosted(Arc::new(Loaded(0.0))).as_ref(), &moved);
        assert_eq!(same.report["hex"], extraction);
        // The built-in writes its own section: it is not wrapped.
        let builtin: Arc<dyn Stage> = Arc::new(polycube_improve_hex::PadAndSmooth);
        assert!(Arc::ptr_eq(&hosted(builtin.clone()), &builtin));
    }
}
