//! Plugin: the `tetrahedralize` stage by TetGen (Si 2015), through the
//! `tritet` crate, which builds TetGen's C++ sources. TetGen is under the
//! AGPL-3.0, so this plugin is too (see `LICENSE` beside this crate); the
//! daemon and every other crate stay MIT OR Apache-2.0, and only load it.
//!
//! The validated, outward-oriented surface becomes TetGen's piecewise
//! linear complex: one facet per triangle, its marker the index + 1 of the
//! triangle's reference, so the boundary faces of the tet mesh come back
//! with the input's references (STL solids, OBJ groups). A point inside
//! each void is given as a hole, or TetGen would fill the void. TetGen runs
//! with `-pq` (its quality bound, radius-edge ratio 2) and a maximum volume
//! from [`polycube_pipeline::tetrahedralize::tet_size`], the tet edge
//! following the hex size asked of quantize. A tet input passes through.
//!
//! Exports one `tetrahedralize` stage named "tetgen" taking `edge_length`,
//! `hex_edge_length` or `hexes`.

use std::sync::Mutex;

use polycube_mesh::{RawMesh, SurfaceMesh, Vec3, union_find::UnionFind};
use polycube_pipeline::tetrahedralize::{SIZE_PARAMETERS, filled, pass_tet_input, tet_size};
use polycube_pipeline::{
    Origin, ParamSpec, Params, PipelineState, RunContext, Stage, StageError, StageInfo, StageKind,
    check_params,
};
use serde_json::json;

/// The stage's name.
pub const NAME: &str = "tetgen";

polycube_plugin_abi::export_plugin!(stages);

/// The stages this plugin exports.
pub fn stages() -> Vec<Box<dyn Stage>> {
    vec![Box::new(Tetgen)]
}

/// TetGen keeps process-wide state (its exact-arithmetic set-up), so one
/// run at a time.
static TETGEN: Mutex<()> = Mutex::new(());

/// The `tetrahedralize` stage "tetgen".
pub struct Tetgen;

impl Stage for Tetgen {
    fn info(&self) -> StageInfo {
        StageInfo {
            kind: StageKind::Tetrahedralize,
            name: NAME.into(),
            version: env!("CARGO_PKG_VERSION").into(),
            // The host replaces this with the library's path when it loads it.
            origin: Origin::Plugin(env!("CARGO_PKG_NAME").into()),
        }
    }

    fn parameters(&self) -> Option<&'static [ParamSpec]> {
        Some(&SIZE_PARAMETERS)
    }

    fn run(
        &self,
        state: &PipelineState,
        params: &Params,
        ctx: &mut RunContext,
    ) -> Result<PipelineState, StageError> {
        check_params(self, params)?;
        if let Some(next) = pass_tet_input(state, NAME) {
            return Ok(next);
        }
        let surface = state.surface.as_deref().ok_or_else(|| {
            StageError::precondition("the state holds neither tets nor a surface")
        })?;
        let size = tet_size(surface, params)?;
        ctx.progress(
            Some(0.0),
            format!(
                "TetGen: {} triangles, tet edge {:.4}",
                surface.triangles.len(),
                size.edge_length
            ),
        );
        ctx.check_cancelled()?;
        let start = std::time::Instant::now();
        let raw = tetrahedralize(surface, size.max_volume)?;
        let seconds = start.elapsed().as_secs_f64();
        ctx.check_cancelled()?;
        let section = json!({
            "implementation": NAME,
            "edge_length": size.edge_length,
            "max_volume": size.max_volume,
            "size_from": size.source,
            "holes": surface.shells - 1,
            "tetgen_s": seconds,
        });
        let next = filled(state, &raw, section)?;
        ctx.progress(Some(1.0), format!("{} tets", raw.tets.len()));
        Ok(next)
    }
}

/// A point inside each void of `surface`: just inside (on the void's side
/// of) a triangle of each shell but the largest.
fn hole_points(surface: &SurfaceMesh) -> Vec<[f64; 3]> {
    if surface.shells < 2 {
        return Vec::new();
    }
    let mut uf = UnionFind::new(surface.positions.len());
    for t in &surface.triangles {
        uf.union(t[0], t[1]);
        uf.union(t[1], t[2]);
    }
    let p = |v: usize| Vec3::from(surface.positions[v]);
    let mut shells: std::collections::BTreeMap<usize, (f64, usize)> = Default::default();
    for (i, t) in surface.triangles.iter().enumerate() {
        let volume = p(t[0]).dot(&p(t[1]).cross(&p(t[2]))) / 6.0;
        let e = shells.entry(uf.find(t[0])).or_insert((0.0, i));
        e.0 += volume;
    }
    let outer = shells
        .values()
        .max_by(|a, b| a.0.abs().total_cmp(&b.0.abs()))
        .map(|s| s.1);
    shells
        .values()
        .filter(|s| Some(s.1) != outer)
        .map(|&(_, i)| {
            let [a, b, c] = surface.triangles[i].map(p);
            let normal = (b - a).cross(&(c - a));
            let area = 0.5 * normal.norm();
            // The triangles of a void face into it (outward of the solid).
            let x = (a + b + c) / 3.0 + normal.normalize() * (1e-3 * area.sqrt());
            [x.x, x.y, x.z]
        })
        .collect()
}

/// Runs TetGen on `surface` with tets of at most `max_volume`.
fn tetrahedralize(surface: &SurfaceMesh, max_volume: f64) -> Result<RawMesh, StageError> {
    let failed = |why: &str| {
        StageError::Failed(format!(
            "TetGen could not tetrahedralize {}: {why}",
            surface.name
        ))
    };
    let mut refs: Vec<i64> = surface.refs.clone();
    refs.sort_unstable();
    refs.dedup();
    let marker = |t: usize| {
        refs.binary_search(&surface.refs[t])
            .map_or(1, |i| i as i32 + 1)
    };
    let holes = hole_points(surface);
    let _one_at_a_time = TETGEN.lock().unwrap_or_else(|p| p.into_inner());
    let mut tetgen = tritet::Tetgen::new(
        surface.positions.len(),
        Some(vec![3; surface.triangles.len()]),
        Some(0),
        Some(holes.len()),
    )
    .map_err(failed)?;
    for (i, p) in surface.positions.iter().enumerate() {
        tetgen.set_point(i, 0, p[0], p[1], p[2]).map_err(failed)?;
    }
    for (f, t) in surface.triangles.iter().enumerate() {
        for (m, &v) in t.iter().enumerate() {
            tetgen.set_facet_point(f, m, v).map_err(failed)?;
        }
        tetgen.set_facet_marker(f, marker(f)).map_err(failed)?;
    }
    for (h, x) in holes.iter().enumerate() {
        tetgen.set_hole(h, x[0], x[1], x[2]).map_err(failed)?;
    }
    tetgen
        .generate_mesh(false, false, Some(max_volume), None)
        .map_err(failed)?;
    let (np, nc) = (tetgen.out_npoint(), tetgen.out_ncell());
    // tritet reports TetGen's internal errors by returning no tets.
    if nc == 0 || tetgen.out_cell_npoint() != 4 {
        return Err(failed(
            "it produced no tetrahedra (see its message on the daemon's output)",
        ));
    }
    let positions = (0..np)
        .map(|i| {
            [
                tetgen.out_point(i, 0),
                tetgen.out_point(i, 1),
                tetgen.out_point(i, 2),
            ]
        })
        .collect();
    let tets = (0..nc)
        .map(|c| std::array::from_fn(|m| tetgen.out_cell_point(c, m)))
        .collect();
    let mut triangles = Vec::with_capacity(tetgen.out_n_marked_face());
    let mut triangle_refs = Vec::with_capacity(tetgen.out_n_marked_face());
    let mut points = [0i32; 6];
    for i in 0..tetgen.out_n_marked_face() {
        let (m, _) = tetgen.out_marked_face(i, &mut points);
        triangles.push([points[0] as usize, points[1] as usize, points[2] as usize]);
        let r = usize::try_from(m - 1)
            .ok()
            .and_then(|k| refs.get(k))
            .copied()
            .unwrap_or(0);
        triangle_refs.push(r);
    }
    Ok(RawMesh {
        source: surface.name.clone(),
        positions,
        tets,
        triangles,
        triangle_refs,
        ..RawMesh::default()
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;
    use std::sync::atomic::AtomicBool;

    /// The surface of a box of `size` with the face z = 0 as reference 2
    /// and the others 1, optionally with a cubic void inside.
    fn box_surface(void: bool) -> Arc<SurfaceMesh> {
        let mut raw = RawMesh {
            source: "box.obj".into(),
            ..RawMesh::default()
        };
        let mut add_cube = |lo: f64, size: f64, inward: bool| {
            let base = raw.positions.len();
            for i in 0..8 {
                raw.positions
                    .push([0, 1, 2].map(|c| lo + size * ((i >> c) & 1) as f64));
            }
            for q in [
                [0, 2, 3, 1],
                [4, 5, 7, 6],
                [0, 1, 5, 4],
                [2, 6, 7, 3],
                [0, 4, 6, 2],
                [1, 3, 7, 5],
            ] {
                let bottom = q == [0, 2, 3, 1] && !inward;
                for mut t in [[q[0], q[1], q[2]], [q[0], q[2], q[3]]] {
                    if inward {
                        t.swap(1, 2);
                    }
                    raw.triangles.push(t.map(|v| base + v));
                    raw.triangle_refs.push(if bottom { 2 } else { 1 });
                }
            }
        };
        add_cube(0.0, 3.0, false);
        if void {
            add_cube(1.0, 1.0, true);
        }
        Arc::new(SurfaceMesh::from_raw(&raw).unwrap())
    }

    fn run(state: &PipelineState, params: &Params) -> Result<PipelineState, StageError> {
        let cancelled = AtomicBool::new(false);
        let sink = |_| {};
        let mut cache = None;
        Tetgen.run(
            state,
            params,
            &mut RunContext::new(&cancelled, &sink, &mut cache),
        )
    }

    #[test]
    fn a_box_is_filled_at_the_requested_size_with_its_references() {
        let state = PipelineState::new_surface(box_surface(false));
        let next = run(&state, &Params::from_pairs([("hex_edge_length", "0.25")])).unwrap();
        let m = next.mesh.mesh();
        assert!((m.volume() - 27.0).abs() < 1e-9, "{}", m.volume());
        // Tet edge 0.5: at least the box volume over the largest allowed tet.
        let max_volume = 0.125 / (6.0 * 2f64.sqrt());
        assert!(
            m.tet_count() as f64 >= 27.0 / max_volume,
            "{}",
            m.tet_count()
        );
        // TetGen's mesh optimization after refinement may grow a tet a
        // little past the bound; the size is a target, not a limit.
        let largest = (0..m.tet_count())
            .map(|t| m.tet_volume(t))
            .fold(0.0, f64::max);
        assert!(
            largest <= 1.5 * max_volume,
            "{largest} > 1.5 x {max_volume}"
        );
        let refs = &next.mesh.boundary_refs;
        assert_eq!(refs.len(), m.conn().boundary.len());
        for (b, f) in m.conn().boundary.iter().enumerate() {
            let bottom = f.vertices.iter().all(|&v| m.positions()[v].z == 0.0);
            assert_eq!(refs[b], if bottom { 2 } else { 1 }, "boundary facet {b}");
        }
        assert_eq!(
            next.report["tetrahedralize"]["size_from"],
            "hex_edge_length"
        );
        assert!(polycube_pipeline::check_order(&next, StageKind::Cut).is_ok());
    }

    #[test]
    fn a_void_stays_empty_and_tet_input_passes_through() {
        let state = PipelineState::new_surface(box_surface(true));
        let next = run(&state, &Params::from_pairs([("edge_length", "0.5")])).unwrap();
        assert!((next.mesh.mesh().volume() - 26.0).abs() < 1e-9);
        assert_eq!(next.mesh.topology.voids(), 1);
        let tet_state = PipelineState::new(next.mesh.clone());
        let passed = run(&tet_state, &Params::default()).unwrap();
        assert!(Arc::ptr_eq(&passed.mesh, &tet_state.mesh));
        assert!(run(&state, &Params::from_pairs([("nonsense", "1")])).is_err());
    }
}
