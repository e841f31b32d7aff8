//! quadid: identified, physically meaningful models of a quadrotor (the Parrot AR.Drone of the
//! "Modelling and Identification" laboratory) from its flight logs.
//!
//! # Layout
//! The domain core is usable as a library without the server:
//! - [`log`]: reading flight logs (CSV, MAT v5) into one validated `FlightLog` type.
//! - [`model`]: transfer functions, state space, root locus, the quadrotor physics of the
//!   report's section 2, the height loops and the pitch model.
//! - [`simulate`]: time responses with exact zero-order hold and delays, Padé, step metrics.
//! - [`identify`]: the fits (height, pitch, any transfer function): constrained least squares
//!   in Clarabel, Levenberg–Marquardt with bounded QP steps, fit %, 95 % intervals, status.
//! - [`synth`]: the simulator behind the sample logs of `data/`, with their ground truth.
//! - [`montecarlo`]: coverage of the height fits' intervals over many simulated flights, and the
//!   Cramér–Rao bound they are held against.
//! - [`cli`]: the `quadid` command line (the binary's `main` only parses and calls it).
//! - [`plot`]: line and marker plots as SVG text (nice ticks, log axes, legends), for the
//!   dashboard's figures.
//!
//! The shell (feature `server`, on by default) adds the HTTP service and its storage:
//! - [`http`]: axum routes, one module per resource, the JSON error shape, auth, `quadid serve`,
//!   and the dashboard: HTML pages with the lab's figures, rendered by the server.
//! - [`store`]: the SQL on SQLite or PostgreSQL, one module per table (logs, models, jobs), over
//!   the migrations in `migrations/sqlite` and `migrations/postgres`.

pub mod cli;
#[cfg(feature = "server")]
pub mod dashboard;
#[cfg(feature = "server")]
pub mod http;
pub mod identify;
pub mod log;
pub mod model;
pub mod montecarlo;
pub mod plot;
pub mod simulate;
#[cfg(feature = "server")]
pub mod store;
pub mod synth;
