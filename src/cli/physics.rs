//! Subcommands on the physics of the report's section 2: linearisation, height loops, step
//! planning and trim.

use super::{list, print_json, print_rows, CliResult};
use crate::model::height::{self, HeightLoop, HeightScheme};
use crate::model::quadrotor::{self, QuadrotorParams};
use crate::model::tf::pairs;
use clap::{Args, ValueEnum};
use serde_json::json;

/// Physical parameters; defaults are the documented AR.Drone 2.0 values of `QuadrotorParams`.
#[derive(Debug, Args)]
pub struct BodyArgs {
    /// Mass in kg.
    #[arg(long)]
    mass: Option<f64>,
    /// Moment of inertia about x, kg m².
    #[arg(long)]
    jxx: Option<f64>,
    /// Moment of inertia about y, kg m².
    #[arg(long)]
    jyy: Option<f64>,
    /// Moment of inertia about z, kg m².
    #[arg(long)]
    jzz: Option<f64>,
}

impl BodyArgs {
    fn params(&self) -> Result<QuadrotorParams, quadrotor::QuadrotorError> {
        let d = QuadrotorParams::default();
        let p = QuadrotorParams {
            mass: self.mass.unwrap_or(d.mass),
            jxx: self.jxx.unwrap_or(d.jxx),
            jyy: self.jyy.unwrap_or(d.jyy),
            jzz: self.jzz.unwrap_or(d.jzz),
            ..d
        };
        p.validate()?;
        Ok(p)
    }
}

#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct LinearizeArgs {
    #[command(flatten)]
    body: BodyArgs,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

pub fn linearize(args: LinearizeArgs) -> CliResult {
    let mut lin = quadrotor::linearize_analytic(&args.body.params()?)?;
    // Adding +0.0 turns the −0.0 entries of the skew blocks into plain zeros in the output.
    lin.a
        .iter_mut()
        .flatten()
        .chain(lin.b.iter_mut().flatten())
        .for_each(|v| *v += 0.0);
    if args.json {
        return print_json(&json!({
            "state": quadrotor::STATE_NAMES, "input": quadrotor::INPUT_NAMES, "A": lin.a, "B": lin.b,
        }));
    }
    println!("A (rows and columns: {})", quadrotor::STATE_NAMES.join(" "));
    for (name, row) in quadrotor::STATE_NAMES.iter().zip(&lin.a) {
        println!(
            "{name:>6} {}",
            row.iter().map(|v| format!("{v:>8.3}")).collect::<String>()
        );
    }
    println!("B (columns: {})", quadrotor::INPUT_NAMES.join(" "));
    for (name, row) in quadrotor::STATE_NAMES.iter().zip(&lin.b) {
        println!(
            "{name:>6} {}",
            row.iter().map(|v| format!("{v:>10.3}")).collect::<String>()
        );
    }
    Ok(())
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum SchemeArg {
    InnerOuter,
    Pd,
}

#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct HeightLoopArgs {
    /// Mass in kg.
    #[arg(long)]
    mass: f64,
    /// Outer (height) gain.
    #[arg(long)]
    kp: f64,
    /// Inner (vertical speed) or derivative gain.
    #[arg(long)]
    kd: f64,
    #[arg(long, value_enum, default_value = "inner-outer")]
    scheme: SchemeArg,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

pub fn height_loop(args: HeightLoopArgs) -> CliResult {
    let scheme = match args.scheme {
        SchemeArg::InnerOuter => HeightScheme::InnerOuter,
        SchemeArg::Pd => HeightScheme::Pd,
    };
    let hl = HeightLoop::new(args.mass, args.kp, args.kd, scheme)?;
    let g = hl.closed_loop()?;
    let (wn, zeta) = hl.wn_zeta();
    let (poles, zeros) = (pairs(&g.poles()), pairs(&g.zeros()));
    if args.json {
        return print_json(&json!({
            "num": g.num(), "den": g.den(), "poles": poles, "zeros": zeros, "wn": wn, "zeta": zeta,
        }));
    }
    let fmt = |z: &[[f64; 2]]| {
        z.iter()
            .map(|p| format!("{:.4}{:+.4}j", p[0], p[1]))
            .collect::<Vec<_>>()
            .join(", ")
    };
    print_rows(&[
        ("H/Href num", list(g.num())),
        ("H/Href den", list(g.den())),
        ("poles", fmt(&poles)),
        ("zeros", fmt(&zeros)),
        ("wn (rad/s)", format!("{wn:.6}")),
        ("zeta", format!("{zeta:.6}")),
    ]);
    Ok(())
}

#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct PlanArgs {
    /// Outer (height) gain, (m/s)/m.
    #[arg(long)]
    kp: f64,
    /// Vertical-speed reference limit, m/s.
    #[arg(long, default_value_t = 1.0)]
    vz_max: f64,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

pub fn plan_height_step(args: PlanArgs) -> CliResult {
    let step = height::max_height_step(args.kp, args.vz_max)?;
    if args.json {
        return print_json(&json!({ "max_step_m": step }));
    }
    print_rows(&[("max step (m)", format!("{step:.6}"))]);
    Ok(())
}

#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct TrimArgs {
    /// Mass in kg.
    #[arg(long)]
    mass: f64,
    /// Commanded acceleration along north (x, NED), m/s².
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    ax: f64,
    /// Commanded acceleration along east (y, NED), m/s².
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    ay: f64,
    /// Commanded acceleration down (z, NED), m/s².
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    az: f64,
    /// Yaw, rad.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    yaw: f64,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

pub fn trim(args: TrimArgs) -> CliResult {
    let params = QuadrotorParams {
        mass: args.mass,
        ..QuadrotorParams::default()
    };
    params.validate()?;
    for (name, v) in [
        ("ax", args.ax),
        ("ay", args.ay),
        ("az", args.az),
        ("yaw", args.yaw),
    ] {
        if !v.is_finite() {
            return Err(format!("--{name} must be a finite number, got {v}").into());
        }
    }
    let t = quadrotor::trim(&params, [args.ax, args.ay, args.az], args.yaw)?;
    if args.json {
        return print_json(&json!({ "thrust": t.thrust, "roll": t.roll, "pitch": t.pitch }));
    }
    print_rows(&[
        ("thrust (N)", format!("{:.6}", t.thrust)),
        ("roll (rad)", format!("{:.6}", t.roll)),
        ("pitch (rad)", format!("{:.6}", t.pitch)),
    ]);
    Ok(())
}

#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct RootLocusArgs {
    /// Mass in kg.
    #[arg(long)]
    mass: f64,
    /// Inner (vertical speed) gain kd; several, separated by commas, give one locus each.
    #[arg(long, value_delimiter = ',', required = true)]
    kd: Vec<f64>,
    /// The largest kp of the locus.
    #[arg(long, default_value_t = 5.0)]
    kp_max: f64,
    /// Number of gains from 0 to kp_max.
    #[arg(long, default_value_t = 101)]
    points: usize,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// The report's figure 3: closed-loop height poles over kp for each kd.
pub fn root_locus(args: RootLocusArgs) -> CliResult {
    if !(args.kp_max.is_finite() && args.kp_max > 0.0) || !(2..=100_000).contains(&args.points) {
        return Err(format!(
            "need kp_max > 0 and 2 <= points <= 100000, got {} and {}",
            args.kp_max, args.points
        )
        .into());
    }
    let kps: Vec<f64> = (0..args.points)
        .map(|i| args.kp_max * i as f64 / (args.points - 1) as f64)
        .collect();
    for kd in &args.kd {
        let rl = height::kp_root_locus(args.mass, *kd, &kps)?;
        if args.json {
            print_json(
                &json!({ "mass": args.mass, "kd": kd, "kd_over_m": kd / args.mass, "gains": rl.gains, "branches": rl.branches, "breakaway": rl.breakaway }),
            )?;
            continue;
        }
        let meet = rl
            .breakaway
            .iter()
            .map(|b| format!("s = {:.4} at kp = {:.4}", b.s, b.gain))
            .collect::<Vec<_>>()
            .join(", ");
        print_rows(&[
            ("kd, kd/m", format!("{kd:.4}, {:.4}", kd / args.mass)),
            ("open-loop poles", format!("0, {:.4}", -kd / args.mass)),
            ("branches meet", meet),
            (
                "poles at kp_max",
                rl.branches
                    .iter()
                    .map(|b| {
                        b.last()
                            .map_or(String::new(), |p| format!("{:.4}{:+.4}j", p[0], p[1]))
                    })
                    .collect::<Vec<_>>()
                    .join(", "),
            ),
        ]);
        println!();
    }
    Ok(())
}
