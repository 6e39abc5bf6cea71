//! Writing results: JSON and CSV (atomically: write a temporary file, then rename), and the
//! figures of the paper (SVG).

pub mod figures;

use std::io::Write;
use std::path::Path;

use crate::error::Error;
pub mod compare_figure;

use crate::moo::FrontState;

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |source| Error::Io {
        path: path.display().to_string(),
        source,
    }
}

/// Write `bytes` to `path` atomically: a reader sees the old or the new file, never a torn one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), Error> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    let tmp = dir.join(format!(
        ".{}.tmp{}",
        path.file_name().and_then(|s| s.to_str()).unwrap_or("out"),
        std::process::id()
    ));
    let written = (|| {
        let mut f = std::fs::File::create(&tmp).map_err(io_err(&tmp))?;
        f.write_all(bytes).map_err(io_err(&tmp))?;
        f.sync_all().map_err(io_err(&tmp))?;
        std::fs::rename(&tmp, path).map_err(io_err(path))
    })();
    if written.is_err() {
        // no `.NAME.tmpPID` left behind
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

/// `front.json`.
pub fn write_front_json(path: &Path, state: &FrontState) -> Result<(), Error> {
    let text = serde_json::to_string_pretty(state).map_err(|e| Error::Parse {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    write_atomic(path, text.as_bytes())
}

/// Read a saved `front.json`.
pub fn read_front_json(path: &Path) -> Result<FrontState, Error> {
    let text = crate::input::read_text(path, crate::input::InputKind::FrontJson)?;
    serde_json::from_str(&text).map_err(|e| Error::Parse {
        path: path.display().to_string(),
        message: e.to_string(),
    })
}

/// `front.csv`: one row per Pareto point, ordered along the front.
pub fn front_csv(state: &FrontState) -> String {
    let mut s = String::from("along,J1,J2,target_J1,target_J2,status,origin,iterations,time_s\n");
    for p in &state.points {
        let origin = match p.origin {
            crate::moo::Origin::Solved => "solved",
            crate::moo::Origin::Fallback => "fallback",
            crate::moo::Origin::Evolutionary => "evolutionary",
        };
        s.push_str(&format!(
            "{},{:.12e},{:.12e},{:.12e},{:.12e},{},{origin},{},{:.4}\n",
            p.along,
            p.j1,
            p.j2,
            p.target[0],
            p.target[1],
            p.status.map_or("none", |s| s.as_str()),
            p.iterations,
            p.time_s
        ));
    }
    s
}
