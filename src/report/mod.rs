//! Writing results: JSON and CSV (atomically: write a temporary file, then rename), and the
//! figures of the paper (SVG).

pub mod figures;

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::Error;
pub mod compare_figure;

use crate::moo::FrontState;

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |source| Error::Io {
        path: path.display().to_string(),
        source,
    }
}

/// The infix of the temporaries of [`write_atomic`]: `NAME` is written through `.NAME.tmpPID`
/// in the same folder, `PID` the id of the writing process.
const TEMP_INFIX: &str = ".tmp";

/// Write `bytes` to `path` atomically: a reader sees the old or the new file, never a torn one.
///
/// The bytes go to `.NAME.tmpPID` beside `path` (created exclusively, so never through a
/// symbolic link planted there; a leftover of that name, from an earlier process with the same
/// id, is removed first), which is then renamed over `path`.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), Error> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    let tmp = dir.join(format!(
        ".{}{TEMP_INFIX}{}",
        path.file_name().and_then(|s| s.to_str()).unwrap_or("out"),
        std::process::id()
    ));
    // a stale temporary of this name (or a link): removed, not followed
    if std::fs::symlink_metadata(&tmp).is_ok_and(|m| !m.is_dir()) {
        std::fs::remove_file(&tmp).map_err(io_err(&tmp))?;
    }
    let written = (|| {
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
            .map_err(io_err(&tmp))?;
        f.write_all(bytes).map_err(io_err(&tmp))?;
        f.sync_all().map_err(io_err(&tmp))?;
        std::fs::rename(&tmp, path).map_err(io_err(path))
    })();
    if written.is_err() {
        // no `.NAME.tmpPID` left behind (unless it is not ours: a directory)
        if std::fs::symlink_metadata(&tmp).is_ok_and(|m| m.is_file()) {
            let _ = std::fs::remove_file(&tmp);
        }
    }
    written
}

/// Whether `file_name` is a temporary of [`write_atomic`] for one of `names`:
/// `.NAME.tmp` followed by one or more decimal digits.
pub fn is_temporary_of(file_name: &str, names: &[&str]) -> bool {
    names.iter().any(|name| {
        file_name
            .strip_prefix('.')
            .and_then(|rest| rest.strip_prefix(*name))
            .and_then(|rest| rest.strip_prefix(TEMP_INFIX))
            .is_some_and(|pid| !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit()))
    })
}

/// Remove from `dir` the temporaries [`write_atomic`] left for the files `names` (a process
/// killed between writing and renaming leaves one): only entries of `dir` itself whose name
/// matches [`is_temporary_of`] and that are regular files or symbolic links (a link is
/// removed, never what it points to). Returns the removed paths, in name order.
///
/// Only for a caller that holds the folder's lock: a temporary of a writer that is still
/// running would be removed under it.
pub fn remove_stale_temporaries(dir: &Path, names: &[&str]) -> Result<Vec<PathBuf>, Error> {
    let mut removed = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(io_err(dir))? {
        let entry = entry.map_err(io_err(dir))?;
        let Some(file_name) = entry.file_name().to_str().map(str::to_string) else {
            continue;
        };
        if !is_temporary_of(&file_name, names) {
            continue;
        }
        let path = entry.path();
        let kind = entry.file_type().map_err(io_err(&path))?;
        if kind.is_file() || kind.is_symlink() {
            std::fs::remove_file(&path).map_err(io_err(&path))?;
            removed.push(path);
        }
    }
    removed.sort();
    Ok(removed)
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

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp_dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("dmoc-report-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn temporaries_are_recognized_by_dmoc_s_naming_only() {
        let names = ["front.json", "front.csv"];
        for yes in [".front.json.tmp1", ".front.csv.tmp4294967295"] {
            assert!(is_temporary_of(yes, &names), "{yes}");
        }
        for no in [
            "front.json",
            ".front.json.tmp",
            ".front.json.tmp12a",
            "front.json.tmp12",
            ".front.json.tmp-1",
            ".other.tmp12",
            ".front.jsonx.tmp12",
            "..front.json.tmp12",
        ] {
            assert!(!is_temporary_of(no, &names), "{no}");
        }
    }

    #[test]
    fn stale_temporaries_are_removed_and_nothing_else_is() {
        let dir = tmp_dir("stale");
        let victim = dir.join("victim");
        std::fs::write(&victim, "precious").unwrap();
        let out = dir.join("out");
        std::fs::create_dir_all(out.join(".front.csv.tmp7")).unwrap(); // a folder: kept
        for f in [
            ".front.json.tmp12",
            ".front.csv.tmp99999",
            "keep.tmp1",
            ".front.json.tmpX",
        ] {
            std::fs::write(out.join(f), "x").unwrap();
        }
        std::os::unix::fs::symlink(&victim, out.join(".front.json.tmp5")).unwrap();
        let removed = remove_stale_temporaries(&out, &["front.json", "front.csv"]).unwrap();
        let names: Vec<_> = removed
            .iter()
            .map(|p| p.file_name().unwrap().to_str().unwrap().to_string())
            .collect();
        assert_eq!(
            names,
            [
                ".front.csv.tmp99999",
                ".front.json.tmp12",
                ".front.json.tmp5"
            ]
        );
        for kept in ["keep.tmp1", ".front.json.tmpX", ".front.csv.tmp7"] {
            assert!(out.join(kept).exists(), "{kept}");
        }
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn an_atomic_write_does_not_follow_a_link_planted_at_its_temporary() {
        let dir = tmp_dir("planted");
        let victim = dir.join("victim");
        std::fs::write(&victim, "precious").unwrap();
        let target = dir.join("front.csv");
        let planted = dir.join(format!(".front.csv.tmp{}", std::process::id()));
        std::os::unix::fs::symlink(&victim, &planted).unwrap();
        write_atomic(&target, b"new").unwrap();
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "new");
        assert!(std::fs::symlink_metadata(&planted).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
