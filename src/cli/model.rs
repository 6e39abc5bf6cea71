//! `dmoc model FILE.urdf|FILE.toml [--q v1,v2,...] [--qdot ...] [--frame NAME] [--json]`: a
//! URDF robot's model at one state, to check before optimizing: its coordinates, mimic joints,
//! mass matrix, gravity torque and frame; the reader's warnings (and one for a mass matrix that
//! is not positive definite at `q`) go to stderr, and into the JSON.

use std::path::PathBuf;
use std::process::ExitCode;

use dmoc::app::urdf_summary;

#[derive(clap::Args)]
pub struct Args {
    /// A URDF file, or a problem file with `[system] kind = "urdf"`.
    file: PathBuf,
    /// Joint values in coordinate order, comma-separated (default: all 0).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    q: Option<Vec<f64>>,
    /// Joint velocities (default: all 0).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    qdot: Option<Vec<f64>>,
    /// The frame (link) whose position is printed (default: the problem file's, else the last
    /// link depth-first).
    #[arg(long)]
    frame: Option<String>,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let s = urdf_summary(
        &a.file,
        a.frame.as_deref(),
        a.q.as_deref(),
        a.qdot.as_deref(),
    )?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&s)?);
        return Ok(ExitCode::SUCCESS);
    }
    let list = |v: &[f64]| -> String {
        let items: Vec<String> = v.iter().map(|x| format!("{x:.9}")).collect();
        format!("({})", items.join(", "))
    };
    for w in &s.warnings {
        eprintln!("warning: {w}");
    }
    println!("robot           {} ({} degrees of freedom)", s.robot, s.dof);
    println!("joints          {}", s.joints.join(", "));
    for m in &s.mimic_joints {
        println!("mimic           {m}");
    }
    println!("q               {}", list(&s.q));
    println!("qdot            {}", list(&s.qdot));
    println!("mass_matrix");
    for row in &s.mass_matrix {
        println!("                {}", list(row));
    }
    println!("gravity         {} (dV/dq)", list(&s.gravity));
    println!(
        "frame_position  {} m ({})",
        list(&s.frame_position),
        s.frame
    );
    println!("frame_velocity  {} m/s", list(&s.frame_velocity));
    Ok(ExitCode::SUCCESS)
}
