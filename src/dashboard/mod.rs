//! The dashboard's pages: HTML (plots included, as SVG from [`crate::plot`]) rendered from the
//! stored models and logs, their typed fits read through [`crate::identify::Fit`]'s methods.
//! The pages know nothing of HTTP; `http::dashboard` loads what they show and serves them.

/// The most models and logs a page lists (the newest), so that a page costs the same however
/// many are stored; the API's listings page through them all.
pub const RECENT: usize = 200;

pub mod compare;
pub mod downloads;
mod figures;
mod html;
pub mod index;
pub mod model_page;
mod plots;
pub mod side_by_side;
mod signals;
mod summary;
pub mod validation;
