//! Pictures a user looks at first, made headless (no GPU, no window):
//! the input coloured by axis label, the polycube domain, and the hex mesh
//! coloured by scaled Jacobian with the near half cut away, as PNG
//! ([`scenes`], [`raster`]), and `report.html` showing them beside the
//! histograms and the report's key figures ([`report_html`]).

pub mod error;
pub mod raster;
pub mod report_html;
pub mod scenes;

pub use error::RenderError;
pub use raster::{Scene, render_png};
pub use report_html::report_html;
pub use scenes::{domain_scene, hex_scene, input_scene};
