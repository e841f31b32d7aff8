//! quadid: identified, physically meaningful models of a quadrotor (the Parrot AR.Drone of the
//! "Modelling and Identification" laboratory) from its flight logs.
//!
//! # Layout
//! The domain core is usable as a library without the server:
//! - [`log`]: reading flight logs (CSV, MAT v5) into one validated `FlightLog` type, and the
//!   metadata an upload carries (`LogMeta`, its reference schedule parsed once).
//! - [`model`]: transfer functions, state space, the Padé approximant of a delay, root locus,
//!   the quadrotor physics of the report's section 2, the height loops and the pitch model.
//! - [`simulate`]: time responses with exact zero-order hold and delays, from rest at a
//!   record's first levels, step metrics.
//! - [`identify`]: the fits (height, pitch, any transfer function): constrained least squares
//!   in Clarabel, Levenberg–Marquardt with bounded QP steps, fit %, 95 % intervals, status.
//!   Every result is one typed [`identify::Fit`], with what the store, the API and the pages
//!   ask of it as methods; one [`identify::experiment::Selection`] turns a log into an
//!   experiment for the fits, the simulations, the comparisons and the plots alike.
//! - [`synth`]: the simulator behind the sample logs of `data/`, with their ground truth.
//! - [`montecarlo`]: coverage of the height fits' intervals over many simulated flights, and the
//!   Cramér–Rao bound they are held against.
//! - [`api`]: the service's request bodies, decoded and checked (ids, ranges, the size of a
//!   generated signal) before anything is allocated, so the fuzzers try what a request meets.
//! - [`par`]: independent work (files, flights) over a few threads, results in input order.
//! - [`plot`]: line and marker plots as SVG text (nice ticks, log axes, legends), for the
//!   dashboard's figures.
//!
//! Above it, each behind its feature (both on by default):
//! - `cli` (feature `cli`): the `quadid` command line, arguments into the core's options and
//!   tables out (the binary's `main` only parses and calls it).
//! - `store` (feature `server`): the SQL on SQLite or PostgreSQL, one module per table (logs,
//!   models, jobs), over the migrations in `migrations/sqlite` and `migrations/postgres`; it
//!   returns core types (a stored model holds its `Fit`, read back through a versioned decoder).
//! - `dashboard` (feature `server`): the browser dashboard's HTML pages and the lab's figures,
//!   functions of the stored models and logs.
//! - `http` (feature `server`): axum routes, one module per resource, typed fit requests, the
//!   JSON error shape, auth, jobs, `quadid serve`, and the dashboard's routes.
//!
//! Nothing in the core imports the shell.

pub mod api;
#[cfg(feature = "cli")]
pub mod cli;
#[cfg(feature = "server")]
pub mod dashboard;
#[cfg(feature = "server")]
pub mod http;
pub mod identify;
pub mod log;
pub mod model;
pub mod montecarlo;
pub mod par;
pub mod plot;
pub mod simulate;
#[cfg(feature = "server")]
pub mod store;
pub mod synth;
