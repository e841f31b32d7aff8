//! The one table of routes. The router is built from it and a test compares it with
//! api/openapi.yaml both ways, so the contract and the code cannot drift apart.

use super::{
    analysis, compare, dashboard, fits, health, jobs, logs, models, openapi, simulate, validate,
    AppState,
};
use axum::handler::Handler;
use axum::http::Method;
use axum::routing::{on, MethodFilter, MethodRouter};

/// A method and an axum path (`/{id}` for parameters, as OpenAPI writes them too).
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct Route {
    pub method: Method,
    pub path: &'static str,
}

/// Binds `handler` to exactly the method the table names, so the table cannot claim a method
/// that the router does not serve.
fn route<H, T>(method: Method, path: &'static str, handler: H) -> (Route, MethodRouter<AppState>)
where
    H: Handler<T, AppState>,
    T: 'static,
{
    let filter = MethodFilter::try_from(method.clone()).expect("the table uses standard methods");
    (Route { method, path }, on(filter, handler))
}

/// Every route of the service with its handler.
pub fn table() -> Vec<(Route, MethodRouter<AppState>)> {
    use Method as M;
    vec![
        route(M::GET, "/healthz", health::healthz),
        route(M::GET, "/readyz", health::readyz),
        route(M::GET, "/api/openapi.json", openapi::get_openapi),
        route(M::POST, "/api/logs", logs::create_log),
        route(M::GET, "/api/logs", logs::list_logs),
        route(M::GET, "/api/logs/{id}", logs::get_log),
        route(M::DELETE, "/api/logs/{id}", logs::delete_log),
        route(M::GET, "/api/logs/{id}/data", logs::get_log_data),
        route(M::POST, "/api/fits/height", fits::create_height_fit),
        route(M::POST, "/api/fits/pitch-sine", fits::create_pitch_sine_fit),
        route(
            M::POST,
            "/api/fits/pitch-table",
            fits::create_pitch_table_fit,
        ),
        route(M::POST, "/api/fits/pitch-time", fits::create_pitch_time_fit),
        route(M::POST, "/api/fits/tf", fits::create_tf_fit),
        route(M::GET, "/api/jobs", jobs::list_jobs),
        route(M::GET, "/api/jobs/{id}", jobs::get_job),
        route(M::GET, "/api/models", models::list_models),
        route(M::POST, "/api/models/theory", models::create_theory_model),
        route(M::GET, "/api/models/{id}", models::get_model),
        route(M::PATCH, "/api/models/{id}", models::update_model),
        route(M::DELETE, "/api/models/{id}", models::delete_model),
        route(
            M::POST,
            "/api/models/{id}/simulate",
            simulate::simulate_model,
        ),
        route(
            M::POST,
            "/api/models/{id}/validate",
            validate::validate_model,
        ),
        route(M::POST, "/api/models/{id}/plan", validate::plan_model),
        route(M::GET, "/api/models/{id}/bode", analysis::get_bode),
        route(M::GET, "/api/models/{id}/poles", analysis::get_poles),
        route(M::GET, "/api/models/{id}/step", analysis::get_step),
        route(M::POST, "/api/compare", compare::compare_models),
        route(
            M::GET,
            "/api/drones/{drone}/validation",
            validate::drone_validation,
        ),
        // The dashboard: HTML pages and the files they use, over the same store.
        route(M::GET, "/", dashboard::index),
        route(M::GET, "/models/{id}", dashboard::model_page),
        route(
            M::GET,
            "/models/{id}/download.json",
            dashboard::download_json,
        ),
        route(
            M::GET,
            "/models/{id}/download.m",
            dashboard::download_matlab,
        ),
        route(
            M::GET,
            "/models/{id}/download.py",
            dashboard::download_python,
        ),
        route(M::GET, "/compare", dashboard::compare_page),
        route(
            M::GET,
            "/drones/{drone}/validation",
            dashboard::drone_validation_page,
        ),
        route(M::GET, "/assets/dashboard.js", dashboard::script),
        route(M::GET, "/assets/dashboard.css", dashboard::style),
    ]
}

/// The routes without their handlers.
pub fn routes() -> Vec<Route> {
    table().into_iter().map(|(r, _)| r).collect()
}
