//! The stage I implementations registered with the pipeline: the
//! `quaternion_field` stage "intrinsic" (field and map for the current
//! labels) and the `rounding` stage "successive" (resumable successive
//! rounding; `RoundingStep` runs it with `max_steps = 1`).

use std::sync::Arc;
use std::time::Instant;

use serde_json::{Value, json};

use polycube_mesh::PreparedMesh;
use polycube_pipeline::labeling::{label_counts, state_label_structure};
use polycube_pipeline::{
    Cut, ParamSpec, Params, PipelineState, RoundingProgress, RunContext, Stage, StageError,
    StageInfo, StageKind, check_params,
};

use crate::quaternion::IDENTITY;
use crate::successive_rounding::{
    Labeling, SolveStats, Workspace, initial_labeling, run_rounding, solve_for_labels,
};

/// The workspace kept in the stage cache, with what identifies its mesh and cut.
struct Cached {
    mesh: usize,
    cut: usize,
    fingerprint: [usize; 4],
    workspace: Arc<Workspace>,
}

fn fingerprint(mesh: &PreparedMesh, cut: Option<&Cut>) -> [usize; 4] {
    [
        mesh.mesh().tet_count(),
        mesh.mesh().vertex_count(),
        cut.map_or(0, |c| c.cut_facets.len()),
        cut.map_or(0, |c| c.chart.vertex_count()),
    ]
}

/// The workspace of `state`'s mesh and cut: from the cache when it was built
/// for them, else built now (and cached).
fn workspace(
    state: &PipelineState,
    ctx: &mut RunContext,
) -> Result<(Arc<Workspace>, bool), StageError> {
    let mesh_ptr = Arc::as_ptr(&state.mesh) as usize;
    let cut_ptr = state.cut.as_ref().map_or(0, |c| Arc::as_ptr(c) as usize);
    let fp = fingerprint(&state.mesh, state.cut.as_deref());
    if let Some(c) = ctx.cache.as_ref().and_then(|c| c.downcast_ref::<Cached>()) {
        if c.mesh == mesh_ptr && c.cut == cut_ptr && c.fingerprint == fp {
            return Ok((c.workspace.clone(), true));
        }
    }
    if state.cut.is_none() && state.mesh.topology.genus() > 0 {
        return Err(StageError::precondition(format!(
            "the mesh has genus {} and needs a cut first: run Cut",
            state.mesh.topology.genus()
        )));
    }
    ctx.progress(None, "factoring the Poisson matrix");
    let ws = Arc::new(Workspace::new(&state.mesh, state.cut.as_deref())?);
    *ctx.cache = Some(Box::new(Cached {
        mesh: mesh_ptr,
        cut: cut_ptr,
        fingerprint: fp,
        workspace: ws.clone(),
    }));
    Ok((ws, false))
}

pub use crate::stage_params::{ROUNDING_PARAMETERS, rounding_params};

fn stats_from_report(report: Option<&Value>) -> SolveStats {
    let get = |k: &str| {
        report
            .and_then(|r| r.get(k))
            .and_then(Value::as_f64)
            .unwrap_or(0.0)
    };
    SolveStats {
        quaternion_s: get("time_quaternion_s"),
        poisson_s: get("time_poisson_s"),
        field_solves: get("field_solves") as usize,
        field_iterations: get("field_iterations") as usize,
        unconverged_solves: get("unconverged_solves") as usize,
        last_eigenvalue: get("eigenvalue"),
        factorizations: get("factorizations") as usize,
        setup_s: get("time_setup_s"),
        inner_iterations: get("inner_iterations") as usize,
    }
}

fn labeling_report(
    state: &PipelineState,
    implementation: &str,
    stats: &SolveStats,
    extra: Value,
) -> Value {
    let labels = state
        .labels
        .clone()
        .unwrap_or_else(|| vec![None; state.boundary_facet_count()]);
    let structure = state_label_structure(state);
    let mut r = json!({
        "implementation": implementation,
        "iterations": state.rounding.as_ref().map_or(0, |r| r.iterations),
        "complete": state.rounding.as_ref().is_some_and(|r| r.complete),
        "counts": label_counts(&labels),
        "patches": structure.as_ref().map_or(0, |s| s.patch_count),
        "corners": structure.as_ref().map_or(0, |s| s.corners.len()),
        "edges": structure.as_ref().map_or(0, |s| s.edge_count()),
        "field_solves": stats.field_solves,
        "field_iterations": stats.field_iterations,
        "unconverged_solves": stats.unconverged_solves,
        "factorizations": stats.factorizations,
        "eigenvalue": stats.last_eigenvalue,
        "time_quaternion_s": stats.quaternion_s,
        "time_poisson_s": stats.poisson_s,
        "time_setup_s": stats.setup_s,
        "inner_iterations": stats.inner_iterations,
    });
    if let (Some(obj), Some(extra)) = (r.as_object_mut(), extra.as_object()) {
        for (k, v) in extra {
            obj.insert(k.clone(), v.clone());
        }
    }
    r
}

/// The `quaternion_field` stage: the field and map for the current labels
/// (none after a fresh cut: the relaxed problem, whose optimum is a
/// constant field and a rigid map).
#[derive(Debug, Default, Clone, Copy)]
pub struct IntrinsicField;

impl Stage for IntrinsicField {
    fn info(&self) -> StageInfo {
        StageInfo::builtin(
            StageKind::QuaternionField,
            "intrinsic",
            env!("CARGO_PKG_VERSION"),
        )
    }

    fn parameters(&self) -> Option<&'static [ParamSpec]> {
        Some(&ROUNDING_PARAMETERS)
    }

    fn run(
        &self,
        state: &PipelineState,
        params: &Params,
        ctx: &mut RunContext,
    ) -> Result<PipelineState, StageError> {
        let tets = state.mesh.mesh().tet_count();
        check_params(self, params)?;
        let p = rounding_params(params)?;
        let (ws, _) = workspace(state, ctx)?;
        let mut stats = SolveStats {
            poisson_s: ws.setup_poisson_s,
            ..Default::default()
        };
        let labels = state
            .labels
            .clone()
            .unwrap_or_else(|| vec![None; ws.boundary.len()]);
        let start = state.quaternions.as_deref().filter(|q| q.len() == tets);
        ctx.progress(Some(0.0), "solving the quaternion field");
        let check = || ctx.check_cancelled();
        let (solution, map) = solve_for_labels(&ws, &labels, start, &p, &mut stats, &check)?;
        let mut next = state.clone();
        next.quaternions = Some(solution.quaternions);
        next.map = Some(map);
        next.map_stage = Some(StageKind::QuaternionField);
        let report = labeling_report(
            &next,
            "intrinsic",
            &stats,
            json!({ "solver": p.solver.name(), "unit": p.unit_per_tet, "omega": p.omega }),
        );
        next.report.insert("labeling".into(), report);
        ctx.progress(Some(1.0), "quaternion field solved");
        Ok(next)
    }
}

/// The `rounding` stage: successive rounding, resumable step by step.
#[derive(Debug, Default, Clone, Copy)]
pub struct SuccessiveRounding;

impl Stage for SuccessiveRounding {
    fn info(&self) -> StageInfo {
        StageInfo::builtin(StageKind::Rounding, "successive", env!("CARGO_PKG_VERSION"))
    }

    fn parameters(&self) -> Option<&'static [ParamSpec]> {
        Some(&ROUNDING_PARAMETERS)
    }

    fn run(
        &self,
        state: &PipelineState,
        params: &Params,
        ctx: &mut RunContext,
    ) -> Result<PipelineState, StageError> {
        let started = Instant::now();
        let tets = state.mesh.mesh().tet_count();
        check_params(self, params)?;
        let p = rounding_params(params)?;
        let (ws, _) = workspace(state, ctx)?;
        let nb = ws.boundary.len();
        let previous = state
            .report
            .get("labeling")
            .filter(|r| r.get("implementation") == Some(&json!("successive")));
        let mut stats = stats_from_report(previous);
        if previous.is_none() {
            stats.quaternion_s = 0.0;
            stats.poisson_s = 0.0;
        }
        let quaternions = state
            .quaternions
            .clone()
            .filter(|q| q.len() == tets)
            .unwrap_or_else(|| vec![IDENTITY; tets]);
        let map = match &state.map {
            Some(m) if m.len() == ws.poisson.vertices() => m.clone(),
            _ => ws.poisson.solve(&quaternions),
        };
        let mut labeling = match (&state.labels, &state.rounding) {
            (Some(labels), Some(r)) if labels.len() == nb && r.label_changes.len() == nb => {
                Labeling {
                    labels: labels.clone(),
                    label_changes: r.label_changes.clone(),
                    iterations: r.iterations,
                    complete: r.complete,
                    quaternions,
                    map,
                }
            }
            _ => initial_labeling(&ws, quaternions, map),
        };
        let check = || ctx.check_cancelled();
        let progress = |l: &Labeling| {
            let done = l.labels.iter().filter(|x| x.is_some()).count();
            ctx.progress(
                Some(done as f64 / nb.max(1) as f64),
                format!("iteration {}: {done} of {nb} facets labelled", l.iterations),
            );
        };
        run_rounding(&ws, &mut labeling, &p, &mut stats, &check, &progress)?;

        let mut next = state.clone();
        next.labels = Some(labeling.labels);
        next.rounding = Some(RoundingProgress {
            iterations: labeling.iterations,
            label_changes: labeling.label_changes,
            complete: labeling.complete,
        });
        next.quaternions = Some(labeling.quaternions);
        next.map = Some(labeling.map);
        next.map_stage = Some(StageKind::Rounding);
        let previous_time = previous
            .and_then(|r| r.get("time_s"))
            .and_then(Value::as_f64)
            .unwrap_or(0.0);
        let extra = json!({
            "solver": p.solver.name(),
            "unit": p.unit_per_tet,
            "omega": p.omega,
            "recheck": p.recheck,
            "reach": p.reach,
            "label_changes": next.rounding.as_ref().map_or(0, |r| r.label_changes.iter().map(|&c| c as u64).sum::<u64>()),
            "time_s": previous_time + started.elapsed().as_secs_f64(),
        });
        let report = labeling_report(&next, "successive", &stats, extra);
        next.report.insert("labeling".into(), report);
        Ok(next)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_meshes::cube_mesh;
    use polycube_mesh::{PreparedMesh, RawMesh};
    use polycube_pipeline::run_stage;
    use std::sync::atomic::AtomicBool;

    fn cube_state() -> PipelineState {
        let m = cube_mesh(3);
        let raw = RawMesh {
            source: "cube".into(),
            positions: m.position_arrays(),
            tets: m.tets().to_vec(),
            ..Default::default()
        };
        let mut s = PipelineState::new(Arc::new(PreparedMesh::prepare(&raw).unwrap()));
        s.cut = Some(Arc::new(Cut::default()));
        s.history.push((StageKind::Cut, "spanning-tree".into()));
        s
    }

    fn run(
        stage: &dyn Stage,
        state: &PipelineState,
        params: &Params,
        cache: &mut polycube_pipeline::StageCache,
    ) -> Result<PipelineState, StageError> {
        let cancelled = AtomicBool::new(false);
        let progress = |_p: polycube_pipeline::Progress| {};
        let mut ctx = RunContext::new(&cancelled, &progress, cache);
        run_stage(stage, state, params, &mut ctx)
    }

    #[test]
    fn stepping_one_iteration_at_a_time_equals_one_full_run() {
        let fresh = cube_state();
        let mut cache = None;
        let field = run(&IntrinsicField, &fresh, &Params::default(), &mut None).unwrap();
        assert_eq!(field.map_stage, Some(StageKind::QuaternionField));
        let full = run(&SuccessiveRounding, &field, &Params::default(), &mut cache).unwrap();
        let r = full.rounding.as_ref().unwrap();
        assert!(r.complete && r.iterations > 2);
        assert_eq!(full.report["labeling"]["patches"], 6);
        assert_eq!(full.report["labeling"]["corners"], 8);

        let one = Params::from_pairs([("max_steps", "1")]);
        let mut state = field.clone();
        let mut cache = None;
        let mut calls = 0;
        loop {
            state = run(&SuccessiveRounding, &state, &one, &mut cache).unwrap();
            calls += 1;
            // Every step leaves a complete snapshot.
            assert!(state.labels.is_some() && state.quaternions.is_some() && state.map.is_some());
            assert_eq!(state.map_stage, Some(StageKind::Rounding));
            if state.rounding.as_ref().unwrap().complete {
                break;
            }
            assert!(calls < 100);
        }
        assert_eq!(state.labels, full.labels);
        assert_eq!(state.rounding.as_ref().unwrap().iterations, r.iterations);
    }

    #[test]
    fn bad_parameters_and_cancellation_are_errors_that_keep_the_state() {
        let fresh = cube_state();
        let field = run(&IntrinsicField, &fresh, &Params::default(), &mut None).unwrap();
        for (k, v) in [
            ("omega", "-1"),
            ("solver", "magic"),
            ("recheck", "maybe"),
            ("reach", "-0.1"),
            ("tie_angle", "90"),
            ("angle_tolerance", "0"),
            ("inner_iterations", "0"),
            ("shift", "nan"),
            ("unit", "2"),
        ] {
            let e = run(
                &SuccessiveRounding,
                &field,
                &Params::from_pairs([(k, v)]),
                &mut None,
            )
            .unwrap_err();
            assert!(
                matches!(e, StageError::InvalidParameter(_)),
                "{k} = {v}: {e:?}"
            );
        }
        let cancelled = AtomicBool::new(true);
        let progress = |_p: polycube_pipeline::Progress| {};
        let mut cache = None;
        let mut ctx = RunContext::new(&cancelled, &progress, &mut cache);
        let e = SuccessiveRounding
            .run(&field, &Params::default(), &mut ctx)
            .unwrap_err();
        assert_eq!(e, StageError::Cancelled);
        assert!(field.labels.is_none());
    }
}
