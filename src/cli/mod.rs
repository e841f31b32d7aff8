//! The `quadid` command line: each subcommand prints a readable table, or one JSON object per
//! result with `--json`, for lab scripts.

mod fit;
mod physics;
mod plan;
mod validate;

use clap::{Parser, Subcommand};
use std::fmt::Display;

#[derive(Debug, Parser)]
#[command(
    name = "quadid",
    version,
    about = "Identified models of a quadrotor from its flight logs"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// The linearised model at hover (A, B of the report's eqs 32 and 34).
    Linearize(physics::LinearizeArgs),
    /// The closed-loop height transfer function of a scheme and its gains (eqs 41, 42).
    HeightLoop(physics::HeightLoopArgs),
    /// The largest height step a gain kp allows before the speed reference saturates.
    PlanHeightStep(physics::PlanArgs),
    /// Thrust, roll and pitch that produce a commanded acceleration at a yaw (eqs 17-19).
    Trim(physics::TrimArgs),
    /// Closed-loop height poles over kp for one or more kd (the report's figure 3).
    RootLocus(physics::RootLocusArgs),
    /// Write the sample logs of data/ and their ground truth (deterministic).
    MakeData {
        /// Output folder.
        #[arg(long, default_value = "data")]
        out: std::path::PathBuf,
    },
    /// Identify a model from flight logs.
    #[command(subcommand)]
    Fit(fit::FitCommand),
    /// Judge a fitted model on other logs: fit %, residual whiteness and input-residual
    /// cross-correlation (MATLAB's compare and resid).
    Validate(validate::ValidateArgs),
    /// The height flights (kp, step) that would shrink a loop model's intervals most.
    Plan(plan::PlanArgs),
    /// The HTTP service: logs, fits and models over HTTP, kept in SQLite.
    #[cfg(feature = "server")]
    Serve(ServeArgs),
    /// Copy the SQLite database, while the server runs, to a new file the server can start on.
    #[cfg(feature = "server")]
    Backup(BackupArgs),
}

impl Command {
    /// The long-running service, which must outlive its clients' broken connections.
    pub fn is_service(&self) -> bool {
        #[cfg(feature = "server")]
        if matches!(self, Command::Serve(_)) {
            return true;
        }
        false
    }
}

/// What `quadid backup` copies, and where to.
#[cfg(feature = "server")]
#[derive(Debug, clap::Args)]
pub struct BackupArgs {
    /// The database to copy, as `quadid serve --db` takes it (default `DATABASE_URL`, else
    /// `quadid.db`).
    #[arg(long)]
    pub db: Option<String>,
    /// The new file to write (it must not exist).
    pub dest: std::path::PathBuf,
}

/// Where `quadid serve` listens and stores. Writes need `Authorization: Bearer $QUADID_TOKEN`
/// when that variable is set.
#[cfg(feature = "server")]
#[derive(Debug, clap::Args)]
pub struct ServeArgs {
    /// Address to listen on.
    #[arg(long, default_value = "127.0.0.1:8080")]
    pub addr: std::net::SocketAddr,
    /// The database: a SQLite file path or `sqlite://PATH` (created if missing), or a
    /// `postgres://user:password@host:port/db` URL; default `DATABASE_URL`, else `quadid.db`.
    /// Migrated at start.
    #[arg(long)]
    pub db: Option<String>,
}

/// What a subcommand failed on, printed as `error: ...` with exit status 1.
pub type CliResult = Result<(), Box<dyn std::error::Error>>;

/// Runs one parsed command.
pub fn run(cli: Cli) -> CliResult {
    match cli.command {
        Command::Linearize(a) => physics::linearize(a),
        Command::HeightLoop(a) => physics::height_loop(a),
        Command::PlanHeightStep(a) => physics::plan_height_step(a),
        Command::Trim(a) => physics::trim(a),
        Command::RootLocus(a) => physics::root_locus(a),
        Command::Fit(c) => fit::run(c),
        Command::Validate(a) => validate::run(a),
        Command::Plan(a) => plan::run(a),
        Command::MakeData { out } => make_data(&out),
        #[cfg(feature = "server")]
        Command::Serve(a) => crate::http::run(a.addr, crate::http::database_url(a.db)),
        #[cfg(feature = "server")]
        Command::Backup(a) => backup(a),
    }
}

#[cfg(feature = "server")]
fn backup(a: BackupArgs) -> CliResult {
    let url = crate::http::database_url(a.db);
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    runtime.block_on(async {
        let db = crate::store::Db::connect(&url, 1).await?;
        crate::store::backup(&db, &a.dest).await?;
        db.close().await;
        println!("{} copied to {}", url, a.dest.display());
        Ok(())
    })
}

/// Prints a value as one line of JSON.
pub(crate) fn print_json(value: &impl serde::Serialize) -> CliResult {
    println!("{}", serde_json::to_string(value)?);
    Ok(())
}

/// Prints `name  value` rows aligned on the names.
pub(crate) fn print_rows(rows: &[(&str, String)]) {
    let width = rows.iter().map(|(n, _)| n.len()).max().unwrap_or(0);
    for (name, value) in rows {
        println!("{name:<width$}  {value}");
    }
}

/// Formats a list of numbers compactly.
pub(crate) fn list<T: Display>(values: &[T]) -> String {
    values
        .iter()
        .map(|v| format!("{v:.6}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Writes each sample log as CSV with its ground truth beside it as JSON.
fn make_data(out: &std::path::Path) -> CliResult {
    std::fs::create_dir_all(out)?;
    for (name, csv, truth) in crate::synth::sample_data() {
        let path = out.join(&name);
        std::fs::write(&path, csv)?;
        std::fs::write(path.with_extension("truth.json"), truth)?;
        println!("wrote {}", path.display());
    }
    Ok(())
}
