//! The `improve_hex` stage (Sec. 10; issue 6 item 6): the raw hex mesh of
//! extraction is squeezed flat where a polycube edge lies on a smooth part of
//! the boundary, so some hexes have a scaled Jacobian near or below zero.
//! [`snap_to_creases`] first puts hex edges on the input creases the raw
//! boundary cuts across (a sharp edge inside a polycube face), then
//! [`pad`] adds one layer of hexes along the whole boundary ([`pad_quads`]
//! under the part [`quads_to_pad`] chooses around poor hexes), after which
//! [`smooth`] moves the vertices by the barrier energy of [`frame_energy`]
//! (boundary vertices sliding on the input [`Surface`], fixed near its
//! creases) until every hex is positive, never letting a hex fall below a
//! floor it was above, and [`raise_minimum`] then lifts the worst hexes by a
//! max-min ascent (crease vertices sliding along their creases).
//! [`PadAndSmooth`] is the built-in stage: it keeps the
//! padded mesh only where the layer helps ([`improve`]) and reports the
//! extracted and the final figures side by side in the `improve_hex` report
//! section (the extracted ones taken from the `extraction` section, not
//! measured again) and the final mesh's full `hex` section; the pipeline
//! keeps the extracted mesh as `raw_hex`.

mod ascent_step;
mod candidates;
pub mod chord_balance;
pub mod crease_snapping;
pub mod figures;
pub mod frame_energy;
pub mod local_padding;
pub mod options;
pub mod padding;
mod scaled_jacobian_gradient;
pub mod smoothing;
pub mod stage;
pub mod surface;
#[cfg(test)]
mod test_meshes;
#[cfg(test)]
mod tests;
mod vertex_freedom;
pub mod worst_hex;

pub use candidates::GOOD_MEAN;
pub use chord_balance::{ChordBalance, balance_chords};
pub use crease_snapping::{CreaseSnapping, snap_to_creases, snap_to_creases_reaching};
pub use figures::{figures, figures_of_section};
pub use local_padding::quads_to_pad;
pub use options::{ImproveOptions, PARAMETERS, PadMode};
pub use padding::{DEFAULT_DEPTH, Padding, pad, pad_quads};
pub use smoothing::{CREASE_GAP, SmoothOptions, Smoothing, smooth};
pub use stage::{HAUSDORFF_TARGET, Improved, PadAndSmooth, improve};
pub use surface::{DEFAULT_FEATURE_ANGLE, Surface, SurfaceQuery};
pub use worst_hex::{Ascent, AscentOptions, RAISE_BELOW, VolumeGuard, raise_mean, raise_minimum};
