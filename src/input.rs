//! Bounded reading of input files: every file dmoc reads goes through [`read_text`] or
//! [`read_bytes`], which refuse what is not a regular file and what is larger than the cap
//! of its [`InputKind`] — before reading it.
//!
//! Without this, `dmoc model /dev/zero` (or a problem file naming `/dev/urandom` as its URDF)
//! reads until the kernel stops the process, and a FIFO blocks it forever. The checks, in
//! order:
//!
//! 1. `std::fs::metadata` (symbolic links followed): a directory, a character or block
//!    device, a FIFO or a socket is refused by its type (a FIFO is never opened, so nothing
//!    blocks);
//! 2. its length against the cap: a larger file is refused without reading a byte;
//! 3. the open file is checked again (it may have been replaced in between) and read with
//!    `take(cap + 1)`, so a file whose length is not known in advance (`/proc` files report
//!    0) or that grows while it is read still stops at the cap.
//!
//! The caps (defaults in [`InputKind::default_cap`]) are far above any real input of their
//! kind and far below what the parsers could hold in memory. [`MAX_INPUT_ENV`]
//! (`DMOC_MAX_INPUT_MB=N`) sets every cap to `N` MiB, the length of one expression in a problem
//! file included ([`InputKind::Expression`]); it is read by [`cap`] at each call (no global
//! state).
//!
//! | kind | default cap |
//! |---|---|
//! | problem file (TOML) | 16 MiB |
//! | one expression in it | 1 MiB |
//! | URDF | 64 MiB |
//! | `.nl` | 1 GiB |
//! | `front.json` (`--resume`, `--controls`) | 1 GiB |
//! | table (`fstar.csv`) | 16 MiB |
//! | kernel statistics (`/proc`) | 1 MiB |
//!
//! This module is a leaf: it imports nothing from the crate.

use std::io::Read;
use std::path::{Path, PathBuf};

/// The environment variable that sets every input cap, in MiB (a whole number ≥ 1).
pub const MAX_INPUT_ENV: &str = "DMOC_MAX_INPUT_MB";

const MIB: u64 = 1 << 20;

/// What a file is read as; each kind has its own cap.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputKind {
    /// A TOML problem file.
    ProblemFile,
    /// A URDF robot description.
    Urdf,
    /// An AMPL `.nl` model.
    Nl,
    /// A saved front (`front.json`, also read by `--resume` and `--controls`).
    FrontJson,
    /// A small table (the `fstar.csv` of reference optima).
    Table,
    /// A statistics file of the kernel (`/proc/...`, length unknown in advance).
    KernelStats,
    /// One expression of a problem file (not a file: its cap is that of
    /// `symbolic::parse::MAX_EXPRESSION_BYTES`, raised with the same variable).
    Expression,
}

impl InputKind {
    /// The default cap in bytes, and why:
    ///
    /// - problem file, 16 MiB: the examples are 1–4 KiB; one expression may be up to 1 MiB
    ///   (the cap of `symbolic::parse`) and a 12-DOF system has 144 + 1 + … of them, but a
    ///   file of generated expressions larger than 16 MiB would need more memory for its
    ///   derivatives and tapes (roughly 100 bytes per input byte) than a workstation has;
    /// - URDF, 64 MiB: robot descriptions are 4–100 KiB (meshes are separate files); the
    ///   XML tree takes about 10× the text;
    /// - `.nl`, 1 GiB: the largest CUTE model here is 3.3 MiB, industrial models reach
    ///   hundreds of MiB; the expression graph takes a few times the file;
    /// - `front.json`, 1 GiB: 36 points of the 7-DOF Panda are 1.5 MiB; a long front of a
    ///   long horizon stays far below this;
    /// - table, 16 MiB: `fstar.csv` has one short line per model;
    /// - kernel statistics, 1 MiB: a `schedstat` line is under 100 bytes;
    /// - one expression, 1 MiB: parsing is linear (about 0.1 s per MiB), but its first and
    ///   second derivatives and their tapes are a multiple of it.
    pub const fn default_cap(self) -> u64 {
        match self {
            InputKind::ProblemFile => 16 * MIB,
            InputKind::Urdf => 64 * MIB,
            InputKind::Nl => 1024 * MIB,
            InputKind::FrontJson => 1024 * MIB,
            InputKind::Table => 16 * MIB,
            InputKind::KernelStats => MIB,
            InputKind::Expression => MIB,
        }
    }

    /// What the file is, for messages.
    pub const fn describe(self) -> &'static str {
        match self {
            InputKind::ProblemFile => "problem file",
            InputKind::Urdf => "URDF file",
            InputKind::Nl => ".nl file",
            InputKind::FrontJson => "front.json",
            InputKind::Table => "table",
            InputKind::KernelStats => "kernel statistics file",
            InputKind::Expression => "expression",
        }
    }
}

/// Why an input file was not read. Displayed as `PATH: REASON` ([`InputError::reason`]).
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    /// The file could not be inspected, opened or read.
    Io {
        /// The file.
        path: PathBuf,
        /// What the file was read as (`problem file`, `URDF`, …).
        kind: &'static str,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// The path names a directory, a device, a FIFO or a socket.
    NotAFile {
        /// The path.
        path: PathBuf,
        /// What the file was to be read as.
        kind: &'static str,
        /// "a directory", "a character device", …
        what: &'static str,
    },
    /// The file is larger than the cap of its kind.
    TooLarge {
        /// The file.
        path: PathBuf,
        /// What the file was read as.
        kind: &'static str,
        /// The length the file reports, or `None` where it reported none (or a smaller one)
        /// and more than `cap` bytes came.
        size: Option<u64>,
        /// The cap of this kind of file (bytes).
        cap: u64,
    },
    /// A text file is not UTF-8.
    NotUtf8 {
        /// The file.
        path: PathBuf,
        /// What the file was read as.
        kind: &'static str,
        /// Byte offset of the first invalid UTF-8 sequence.
        offset: usize,
    },
    /// The environment variable that sets the caps is not a whole number of MiB ≥ 1.
    BadCap {
        /// The variable's value as found.
        value: String,
    },
}

impl InputError {
    /// The file the error is about (`None` for [`InputError::BadCap`]).
    pub fn path(&self) -> Option<&Path> {
        match self {
            InputError::Io { path, .. }
            | InputError::NotAFile { path, .. }
            | InputError::TooLarge { path, .. }
            | InputError::NotUtf8 { path, .. } => Some(path),
            InputError::BadCap { .. } => None,
        }
    }

    /// The message without the path (for callers that name the file themselves).
    pub fn reason(&self) -> String {
        match self {
            InputError::Io { source, .. } => source.to_string(),
            InputError::NotAFile { kind, what, .. } => {
                format!("{what}, not a regular file (a {kind} is read from a regular file only)")
            }
            InputError::TooLarge {
                kind, size, cap, ..
            } => format!(
                "{}, larger than the cap of {} for a {kind}; set {MAX_INPUT_ENV}=N to allow N MiB",
                size_text(*size, *cap),
                bytes_text(*cap)
            ),
            InputError::NotUtf8 { kind, offset, .. } => {
                format!("not UTF-8 text (invalid byte at offset {offset}; a {kind} is UTF-8)")
            }
            InputError::BadCap { value } => {
                format!("{MAX_INPUT_ENV}=`{value}` is not a whole number of MiB (1 or more)")
            }
        }
    }
}

impl std::fmt::Display for InputError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.path() {
            Some(p) => write!(f, "{}: {}", p.display(), self.reason()),
            None => f.write_str(&self.reason()),
        }
    }
}

/// How many characters of an input text an error message quotes around a position.
pub const EXCERPT_CHARS: usize = 40;

/// The largest char boundary of `s` at or below `i`.
fn floor_boundary(s: &str, mut i: usize) -> usize {
    i = i.min(s.len());
    while !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// At most [`EXCERPT_CHARS`] characters of `src` around byte `at`, `…` marking cuts; `None`
/// if `src` is no longer than that.
pub fn excerpt(src: &str, at: usize) -> Option<String> {
    if src.len() <= EXCERPT_CHARS {
        return None;
    }
    let at = floor_boundary(src, at);
    // up to half the window before the column, the rest from it on
    let mut start = at;
    for _ in 0..EXCERPT_CHARS / 2 {
        if start == 0 {
            break;
        }
        start = floor_boundary(src, start - 1);
    }
    let before = src[start..at].chars().count();
    let end = src[at..]
        .char_indices()
        .nth(EXCERPT_CHARS - before)
        .map_or(src.len(), |(k, _)| at + k);
    // the window is short of EXCERPT_CHARS near the end: extend it backwards
    let after = src[at..end].chars().count();
    for _ in 0..EXCERPT_CHARS.saturating_sub(before + after) {
        if start == 0 {
            break;
        }
        start = floor_boundary(src, start - 1);
    }
    let mut out = String::new();
    if start > 0 {
        out.push('…');
    }
    out.push_str(&src[start..end]);
    if end < src.len() {
        out.push('…');
    }
    Some(out)
}

fn bytes_text(n: u64) -> String {
    if n >= MIB && n.is_multiple_of(MIB) {
        format!("{} MiB ({n} bytes)", n / MIB)
    } else {
        format!("{n} bytes")
    }
}

fn size_text(size: Option<u64>, cap: u64) -> String {
    match size {
        Some(n) => bytes_text(n),
        None => format!("more than {cap} bytes"),
    }
}

/// The cap for `kind`: [`MAX_INPUT_ENV`] in MiB if it is set, else the kind's default.
pub fn cap(kind: InputKind) -> Result<u64, InputError> {
    match std::env::var(MAX_INPUT_ENV) {
        Err(std::env::VarError::NotPresent) => Ok(kind.default_cap()),
        Err(std::env::VarError::NotUnicode(v)) => Err(InputError::BadCap {
            value: v.to_string_lossy().into_owned(),
        }),
        Ok(v) => match v.trim().parse::<u64>() {
            Ok(n) if n >= 1 => Ok(n.saturating_mul(MIB)),
            _ => Err(InputError::BadCap { value: v }),
        },
    }
}

/// `None` for a regular file, else what it is.
fn special_type(ft: std::fs::FileType) -> Option<&'static str> {
    use std::os::unix::fs::FileTypeExt;
    if ft.is_file() {
        None
    } else if ft.is_dir() {
        Some("a directory")
    } else if ft.is_char_device() {
        Some("a character device")
    } else if ft.is_block_device() {
        Some("a block device")
    } else if ft.is_fifo() {
        Some("a FIFO (named pipe)")
    } else if ft.is_socket() {
        Some("a socket")
    } else {
        Some("not a regular file")
    }
}

/// Read the whole file at `path`, at most the cap of `kind` (see the module docs).
pub fn read_bytes(path: &Path, kind: InputKind) -> Result<Vec<u8>, InputError> {
    read_bytes_capped(path, kind, cap(kind)?)
}

/// Read the whole file at `path` as UTF-8 text, at most the cap of `kind`.
pub fn read_text(path: &Path, kind: InputKind) -> Result<String, InputError> {
    let bytes = read_bytes(path, kind)?;
    String::from_utf8(bytes).map_err(|e| InputError::NotUtf8 {
        path: path.to_path_buf(),
        kind: kind.describe(),
        offset: e.utf8_error().valid_up_to(),
    })
}

/// [`read_bytes`] with an explicit cap (bytes).
pub fn read_bytes_capped(path: &Path, kind: InputKind, cap: u64) -> Result<Vec<u8>, InputError> {
    let what = kind.describe();
    let io = |source| InputError::Io {
        path: path.to_path_buf(),
        kind: what,
        source,
    };
    let check = |meta: &std::fs::Metadata| -> Result<u64, InputError> {
        if let Some(t) = special_type(meta.file_type()) {
            return Err(InputError::NotAFile {
                path: path.to_path_buf(),
                kind: what,
                what: t,
            });
        }
        let len = meta.len();
        if len > cap {
            return Err(InputError::TooLarge {
                path: path.to_path_buf(),
                kind: what,
                size: Some(len),
                cap,
            });
        }
        Ok(len)
    };
    // before opening: opening a FIFO would block until a writer comes
    check(&std::fs::metadata(path).map_err(io)?)?;
    let file = std::fs::File::open(path).map_err(io)?;
    let len = check(&file.metadata().map_err(io)?)?;
    // `len` is a hint only (0 for /proc files); the bound is `take`
    let mut buf = Vec::with_capacity(usize::try_from(len).unwrap_or(0).saturating_add(1));
    file.take(cap.saturating_add(1))
        .read_to_end(&mut buf)
        .map_err(io)?;
    if buf.len() as u64 > cap {
        return Err(InputError::TooLarge {
            path: path.to_path_buf(),
            kind: what,
            size: None,
            cap,
        });
    }
    Ok(buf)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("dmoc-input-{}-{name}", std::process::id()));
        let _ = std::fs::remove_file(&d);
        d
    }

    #[test]
    fn regular_files_under_the_cap_are_read() {
        let p = tmp("small");
        std::fs::write(&p, "abc").unwrap();
        assert_eq!(read_bytes_capped(&p, InputKind::Table, 3).unwrap(), b"abc");
        let e = read_bytes_capped(&p, InputKind::Table, 2).unwrap_err();
        let msg = e.to_string();
        assert!(
            matches!(
                e,
                InputError::TooLarge {
                    size: Some(3),
                    cap: 2,
                    ..
                }
            ),
            "{msg}"
        );
        assert!(
            msg.contains("3 bytes") && msg.contains(MAX_INPUT_ENV),
            "{msg}"
        );
        std::fs::write(&p, [b'a', 0xff, b'b']).unwrap();
        let e = read_text(&p, InputKind::Table).unwrap_err();
        assert!(matches!(e, InputError::NotUtf8 { offset: 1, .. }), "{e}");
        std::fs::remove_file(&p).unwrap();
    }

    #[test]
    fn special_files_are_refused_by_type() {
        for (path, what) in [
            ("/dev/zero", "character device"),
            ("/dev/null", "character device"),
            ("/tmp", "directory"),
        ] {
            let e = read_bytes(Path::new(path), InputKind::Urdf).unwrap_err();
            assert!(e.to_string().contains(what), "{e}");
        }
        let e = read_bytes(Path::new("/nonexistent/x.toml"), InputKind::ProblemFile).unwrap_err();
        assert!(matches!(e, InputError::Io { .. }), "{e}");
    }

    #[test]
    fn files_of_unknown_length_stop_at_the_cap() {
        // /proc files report length 0
        let p = Path::new("/proc/self/maps");
        if p.exists() {
            let all = read_bytes_capped(p, InputKind::KernelStats, 1 << 20).unwrap();
            assert!(!all.is_empty());
            let e = read_bytes_capped(p, InputKind::KernelStats, 10).unwrap_err();
            assert!(
                matches!(
                    e,
                    InputError::TooLarge {
                        size: None,
                        cap: 10,
                        ..
                    }
                ),
                "{e}"
            );
            assert!(e.to_string().contains("more than 10 bytes"), "{e}");
        }
    }

    #[test]
    fn excerpts_are_short_and_cut_at_characters() {
        assert_eq!(excerpt("short", 2), None);
        let s: String = (0..100)
            .map(|k| char::from(b'a' + (k % 26) as u8))
            .collect();
        let e = excerpt(&s, 50).unwrap();
        assert_eq!(e, format!("…{}…", &s[30..70]));
        assert_eq!(excerpt(&s, 0).unwrap(), format!("{}…", &s[..40]));
        assert_eq!(excerpt(&s, 100).unwrap(), format!("…{}", &s[60..]));
        // multi-byte characters: never cut inside one, at most 40 of them
        let wide = "é".repeat(100);
        for at in [0, 1, 7, 99, 100, 150, 199, 200, 500] {
            let e = excerpt(&wide, at).unwrap();
            assert!(e.trim_matches('…').chars().count() <= EXCERPT_CHARS, "{e}");
            assert!(e.trim_matches('…').chars().all(|c| c == 'é'), "{e}");
        }
    }

    #[test]
    fn the_messages_give_sizes_in_mib() {
        assert_eq!(bytes_text(16 * MIB), "16 MiB (16777216 bytes)");
        assert_eq!(bytes_text(1000), "1000 bytes");
    }
}
