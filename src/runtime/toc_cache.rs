//! The on-disk TOC cache of the live daemon: a fetched log or param TOC stored as
//! `<dir>/<log|param>-<crc32 as 08x>.json` (serde_json, [`TOC_CACHE_FORMAT`]), so a reconnect to
//! a Crazyflie whose TOC has the same CRC skips the item fetch. A cache without a directory keeps
//! TOCs in memory only (tests, and when no cache directory can be found).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use radio::crtp::toc::TocPort;
use serde::{Deserialize, Serialize};

/// Version of the cache file layout; files with another version are ignored (and rewritten).
pub const TOC_CACHE_FORMAT: u32 = 1;

/// One TOC entry as cached.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TocEntry {
    /// TOC index (the id used on the wire).
    pub index: u16,
    /// Raw type byte (param or log type, by port).
    pub type_byte: u8,
    /// Group name.
    pub group: String,
    /// Variable name.
    pub name: String,
}

/// A whole TOC as cached.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct CachedToc {
    /// [`TOC_CACHE_FORMAT`].
    pub format: u32,
    /// `"log"` or `"param"`.
    pub port: String,
    /// The TOC's CRC32 (the key).
    pub crc32: u32,
    /// Entries in index order.
    pub items: Vec<TocEntry>,
}

impl CachedToc {
    /// A TOC for `port` with `crc32`.
    pub fn new(port: TocPort, crc32: u32, items: Vec<TocEntry>) -> Self {
        CachedToc {
            format: TOC_CACHE_FORMAT,
            port: port_name(port).to_owned(),
            crc32,
            items,
        }
    }

    /// The entry named `group.name`.
    pub fn find(&self, full_name: &str) -> Option<&TocEntry> {
        let (g, n) = full_name.split_once('.')?;
        self.items.iter().find(|e| e.group == g && e.name == n)
    }
}

fn port_name(p: TocPort) -> &'static str {
    match p {
        TocPort::Log => "log",
        TocPort::Param => "param",
    }
}

/// Why a TOC could not be stored.
#[derive(Debug, thiserror::Error)]
pub enum TocCacheError {
    /// Creating the directory or writing the file failed.
    #[error("TOC cache {path}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// Serialising failed.
    #[error("TOC cache: {0}")]
    Json(#[from] serde_json::Error),
}

/// The cache: an optional directory plus an in-memory layer (shared by the links of a radio
/// thread).
#[derive(Debug, Default)]
pub struct TocCache {
    dir: Option<PathBuf>,
    mem: Mutex<HashMap<(&'static str, u32), CachedToc>>,
}

impl TocCache {
    /// A cache in `dir` (`None`: memory only).
    pub fn new(dir: Option<PathBuf>) -> Self {
        TocCache {
            dir,
            mem: Mutex::new(HashMap::new()),
        }
    }

    /// The directory, if any.
    pub fn dir(&self) -> Option<&Path> {
        self.dir.as_deref()
    }

    /// The file for `port` and `crc32` (`None` without a directory).
    pub fn path(&self, port: TocPort, crc32: u32) -> Option<PathBuf> {
        self.dir
            .as_ref()
            .map(|d| d.join(format!("{}-{crc32:08x}.json", port_name(port))))
    }

    /// The cached TOC for `port` with `crc32`, from memory or disk. A file that does not parse,
    /// has another format version or another CRC is ignored.
    pub fn load(&self, port: TocPort, crc32: u32) -> Option<CachedToc> {
        let key = (port_name(port), crc32);
        if let Some(t) = self.mem.lock().ok().and_then(|m| m.get(&key).cloned()) {
            return Some(t);
        }
        let path = self.path(port, crc32)?;
        let text = std::fs::read_to_string(&path).ok()?;
        let t: CachedToc = match serde_json::from_str(&text) {
            Ok(t) => t,
            Err(e) => {
                tracing::warn!(path = %path.display(), error = %e, "ignoring unreadable TOC cache file");
                return None;
            }
        };
        if t.format != TOC_CACHE_FORMAT || t.crc32 != crc32 || t.port != key.0 {
            return None;
        }
        if let Ok(mut m) = self.mem.lock() {
            m.insert(key, t.clone());
        }
        Some(t)
    }

    /// Keep `toc` in memory and, with a directory, write it (to a temporary file, then renamed).
    pub fn store(&self, toc: &CachedToc) -> Result<(), TocCacheError> {
        let port = if toc.port == "param" {
            TocPort::Param
        } else {
            TocPort::Log
        };
        if let Ok(mut m) = self.mem.lock() {
            m.insert((port_name(port), toc.crc32), toc.clone());
        }
        let (Some(dir), Some(path)) = (self.dir.as_ref(), self.path(port, toc.crc32)) else {
            return Ok(());
        };
        let io = |path: &Path| {
            let path = path.to_path_buf();
            move |source| TocCacheError::Io { path, source }
        };
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let text = serde_json::to_string_pretty(toc)?;
        let tmp = path.with_extension("json.tmp");
        std::fs::write(&tmp, text).map_err(io(&tmp))?;
        std::fs::rename(&tmp, &path).map_err(io(&path))?;
        Ok(())
    }
}

/// The default cache directory: `$XDG_CACHE_HOME/flockd/toc`, else `$HOME/.cache/flockd/toc`.
pub fn default_cache_dir() -> Option<PathBuf> {
    let base = std::env::var_os("XDG_CACHE_HOME")
        .filter(|v| !v.is_empty())
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))?;
    Some(base.join("flockd").join("toc"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> CachedToc {
        CachedToc::new(
            TocPort::Log,
            0x1234_abcd,
            vec![TocEntry {
                index: 2,
                type_byte: 7,
                group: "pm".into(),
                name: "vbat".into(),
            }],
        )
    }

    #[test]
    fn file_format_is_pinned() {
        let j = serde_json::to_string(&sample()).unwrap();
        assert_eq!(
            j,
            r#"{"format":1,"port":"log","crc32":305441741,"items":[{"index":2,"type_byte":7,"group":"pm","name":"vbat"}]}"#
        );
    }

    #[test]
    fn round_trips_through_disk_and_ignores_other_versions() {
        let dir = std::env::temp_dir().join(format!("flockd-toc-unit-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let c = TocCache::new(Some(dir.clone()));
        c.store(&sample()).unwrap();
        let p = c.path(TocPort::Log, 0x1234_abcd).unwrap();
        assert!(p.ends_with("log-1234abcd.json"));
        let fresh = TocCache::new(Some(dir.clone()));
        assert_eq!(fresh.load(TocPort::Log, 0x1234_abcd), Some(sample()));
        assert_eq!(fresh.load(TocPort::Param, 0x1234_abcd), None);
        let mut old = sample();
        old.format = 0;
        std::fs::write(&p, serde_json::to_string(&old).unwrap()).unwrap();
        assert_eq!(
            TocCache::new(Some(dir.clone())).load(TocPort::Log, 0x1234_abcd),
            None
        );
        assert_eq!(
            sample().find("pm.vbat").map(|e| e.index),
            Some(2),
            "lookup by full name"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
