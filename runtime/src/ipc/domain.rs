//! A run's own iceoryx2 domain: every file its processes create lives under one root directory
//! and one shared-memory prefix named after the run id. When the run is over, or when an
//! earlier run was killed, all of them can then be removed, including those iceoryx2's own
//! dead-node cleanup cannot find: a process killed while it created its node or a service
//! leaves files that belong to no node iceoryx2 lists (a node "starting" for ever, a service's
//! management segment without its static config).
//!
//! The orchestrator holds the domain's lock file for as long as it runs (an advisory lock the
//! kernel releases when the process dies, however it dies); a domain whose lock is free and
//! whose owner process is gone is stale, and the next run removes it.

use super::IpcError;
use iceoryx2::prelude::{Config, FileName, Path as IoxPath, SemanticString};
use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

/// Where the domains live: beside iceoryx2's default root, so one `rm -r /tmp/iceoryx2` still
/// removes everything.
pub const DOMAINS_DIR: &str = "/tmp/iceoryx2/runs";
/// POSIX shared memory, where iceoryx2 puts its segments under the domain's prefix.
const SHM_DIR: &str = "/dev/shm";

/// The domain's name: 12 hex digits of a hash of the run id. Short, because iceoryx2 puts its
/// event sockets at root + prefix + a listener id of up to 39 digits, and a Unix socket's path
/// has 107 bytes: the domain's root and prefix add 30 to iceoryx2's defaults, leaving 12 spare.
pub fn tag(run_id: &str) -> String {
    // FNV-1a: stable across processes and builds, which std's hasher is not promised to be.
    let hash = run_id.bytes().fold(0xcbf2_9ce4_8422_2325_u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    });
    format!("{:012x}", hash >> 16)
}

fn shm_prefix(tag: &str) -> String {
    format!("iox2_{tag}_")
}

fn root(tag: &str) -> PathBuf {
    Path::new(DOMAINS_DIR).join(tag)
}

/// The domain's shared-memory segments in `/dev/shm`.
fn segments(tag: &str) -> impl Iterator<Item = std::fs::DirEntry> {
    let prefix = shm_prefix(tag);
    std::fs::read_dir(SHM_DIR)
        .into_iter()
        .flatten()
        .flatten()
        .filter(move |e| e.file_name().to_string_lossy().starts_with(&prefix))
}

/// Whether the file at `path` belongs to run `run_id`'s domain.
pub fn holds(run_id: &str, path: &Path) -> bool {
    let tag = tag(run_id);
    path.starts_with(root(&tag))
        || (path.parent() == Some(Path::new(SHM_DIR))
            && path
                .file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with(&shm_prefix(&tag))))
}

fn lock_path(tag: &str) -> PathBuf {
    Path::new(DOMAINS_DIR).join(format!("{tag}.lock"))
}

/// The iceoryx2 configuration of run `run_id`'s domain: its own root directory and prefix, the
/// rest iceoryx2's defaults. Every process of the run derives it from the run id alone.
pub fn config(run_id: &str) -> Result<Config, IpcError> {
    let tag = tag(run_id);
    let mut config = Config::default();
    let prefix = shm_prefix(&tag);
    config.global.prefix = FileName::new(prefix.as_bytes()).map_err(|e| IpcError::Name {
        kind: "file prefix",
        name: prefix.clone(),
        source: Box::new(e),
    })?;
    let root = format!("{}/", root(&tag).display());
    let path = IoxPath::new(root.as_bytes()).map_err(|e| IpcError::Name {
        kind: "root path",
        name: root.clone(),
        source: Box::new(e),
    })?;
    config.global.set_root_path(&path);
    // Dead nodes are removed in one place, by the supervisor once the dead process is reaped
    // (`ipc::remove_dead_nodes`), not by every process that creates a node or opens a
    // service: cleanups that race each other corrupt services (iceoryx2 issue #1578), and a
    // process that cleans up can block on a segment a killed process left half made.
    config.global.node.cleanup_dead_nodes_on_creation = false;
    config.global.node.cleanup_dead_nodes_on_destruction = false;
    config.global.service.cleanup_dead_nodes_on_open = false;
    Ok(config)
}

/// Removes the run's shared-memory segments that a killed process created but never sized:
/// iceoryx2 0.10 waits for ever to open an empty segment (`posix_shared_memory.rs`, an empty
/// mapping retried without its timeout), and its dead-node cleanup opens every segment of a
/// dead node's ports. A live process sizes a segment microseconds after creating it, so one
/// empty for `min_age` is a dead process's.
pub fn remove_unsized_segments(run_id: &str, min_age: std::time::Duration) -> Unsized {
    let mut found = Unsized::default();
    for entry in segments(&tag(run_id)) {
        let Ok(meta) = entry.metadata() else {
            continue;
        };
        if meta.len() != 0 {
            continue;
        }
        let old = meta
            .modified()
            .ok()
            .and_then(|t| t.elapsed().ok())
            .is_some_and(|age| age >= min_age);
        if !old {
            found.young += 1;
        } else if std::fs::remove_file(entry.path()).is_ok() {
            found.removed += 1;
        }
    }
    found
}

/// What [`remove_unsized_segments`] found.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Unsized {
    /// Empty for the minimum age: removed.
    pub removed: usize,
    /// Empty, but younger: being made now, or by a process killed moments ago.
    pub young: usize,
}

/// What removing domains found.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Removed {
    /// Domains (runs) whose files were removed.
    pub runs: usize,
    /// Files removed, shared memory and under the root together.
    pub files: usize,
    /// Files that could not be removed (no permission, or the disk refused).
    pub failed: usize,
}

impl Removed {
    fn add(&mut self, other: Removed) {
        self.runs += other.runs;
        self.files += other.files;
        self.failed += other.failed;
    }
}

/// A run's domain, claimed by the process that supervises the run. [`RunDomain::remove`] (or
/// dropping it) removes every file of the domain: call it once every process of the run has
/// been reaped.
#[derive(Debug)]
pub struct RunDomain {
    tag: String,
    lock: Option<File>,
}

impl RunDomain {
    /// Claims run `run_id`'s domain: creates its root and takes its lock. A domain of the same
    /// name held by a live run (two run ids with one hash) is refused, never shared.
    pub fn claim(run_id: &str) -> std::io::Result<RunDomain> {
        let tag = tag(run_id);
        // The lock before the root: a root without a lock and without files is anyone's to
        // remove (`remove_stale_domains`).
        std::fs::create_dir_all(DOMAINS_DIR)?;
        let mut lock = OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(lock_path(&tag))?;
        lock.try_lock().map_err(|e| match e {
            TryLockError::WouldBlock => std::io::Error::new(
                std::io::ErrorKind::AlreadyExists,
                format!("iceoryx2 domain {tag} is held by another run"),
            ),
            TryLockError::Error(e) => e,
        })?;
        lock.set_len(0)?;
        write!(lock, "{}", std::process::id())?;
        std::fs::create_dir_all(root(&tag))?;
        Ok(RunDomain {
            tag,
            lock: Some(lock),
        })
    }

    /// Removes every file of the domain and releases it.
    pub fn remove(mut self) -> Removed {
        self.remove_files()
    }

    fn remove_files(&mut self) -> Removed {
        let Some(lock) = self.lock.take() else {
            return Removed::default();
        };
        let removed = remove_domain_files(&self.tag);
        let _ = std::fs::remove_file(lock_path(&self.tag));
        drop(lock);
        removed
    }
}

impl Drop for RunDomain {
    fn drop(&mut self) {
        self.remove_files();
    }
}

/// Removes the domains of earlier runs whose supervisor is gone (killed, or the machine lost
/// power): their lock is free and the process that wrote it no longer exists.
pub fn remove_stale_domains() -> Removed {
    let mut total = Removed::default();
    let Ok(entries) = std::fs::read_dir(DOMAINS_DIR) else {
        return total;
    };
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let Some(tag) = name.strip_suffix(".lock") else {
            total.add(remove_if_unowned(&entry.path(), &name));
            continue;
        };
        let Ok(mut lock) = OpenOptions::new().read(true).write(true).open(entry.path()) else {
            continue;
        };
        match lock.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) | Err(TryLockError::Error(_)) => continue,
        }
        let mut owner = String::new();
        let _ = lock.read_to_string(&mut owner);
        if owner_is_alive(owner.trim()) {
            continue;
        }
        let mut removed = remove_domain_files(tag);
        removed.runs = 1;
        total.add(removed);
        let _ = std::fs::remove_file(entry.path());
    }
    total
}

/// A domain no orchestrator claimed (its processes were started by hand or by a test) keeps
/// iceoryx2's management segment and empty folders when its last process ends: removed once no
/// file is left under its root, which a live node always has (its monitor).
fn remove_if_unowned(root_dir: &Path, tag: &str) -> Removed {
    let claimed = Path::new(DOMAINS_DIR).join(format!("{tag}.lock")).exists();
    if claimed || !root_dir.is_dir() || holds_a_file(root_dir) {
        return Removed::default();
    }
    let mut removed = remove_domain_files(tag);
    removed.runs = 1;
    removed
}

fn holds_a_file(dir: &Path) -> bool {
    std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .any(|e| {
            let path = e.path();
            if e.file_type().is_ok_and(|t| t.is_dir()) {
                holds_a_file(&path)
            } else {
                true
            }
        })
}

/// Whether the process `pid` (as the lock file holds it) exists. A lock whose owner did not get
/// to write its pid is taken as its owner's, still starting.
fn owner_is_alive(pid: &str) -> bool {
    match pid.parse::<u32>() {
        Ok(pid) => Path::new(&format!("/proc/{pid}")).exists(),
        Err(_) => pid.is_empty(),
    }
}

fn remove_domain_files(tag: &str) -> Removed {
    let mut removed = Removed::default();
    for entry in segments(tag) {
        count(&mut removed, std::fs::remove_file(entry.path()));
    }
    remove_tree(&root(tag), &mut removed);
    removed
}

fn remove_tree(dir: &Path, removed: &mut Removed) {
    for entry in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let path = entry.path();
        if entry.file_type().is_ok_and(|t| t.is_dir()) {
            remove_tree(&path, removed);
        } else {
            count(removed, std::fs::remove_file(&path));
        }
    }
    let _ = std::fs::remove_dir(dir);
}

fn count(removed: &mut Removed, result: std::io::Result<()>) {
    match result {
        Ok(()) => removed.files += 1,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(_) => removed.failed += 1,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_released_domain_leaves_no_file_and_a_live_one_is_not_stale() {
        let run_id = format!("domaintest{}", std::process::id());
        let domain = RunDomain::claim(&run_id).unwrap();
        let tag = tag(&run_id);
        assert!(
            RunDomain::claim(&run_id).is_err(),
            "a held domain is never shared"
        );
        let shm = Path::new(SHM_DIR).join(format!("{}segment", shm_prefix(&tag)));
        std::fs::write(&shm, b"x").unwrap();
        std::fs::create_dir_all(root(&tag).join("nodes")).unwrap();
        std::fs::write(root(&tag).join("nodes/details"), b"x").unwrap();
        // Held by a live process: not stale.
        remove_stale_domains();
        assert!(shm.exists());
        let removed = domain.remove();
        assert_eq!((removed.files, removed.failed), (2, 0));
        assert!(!shm.exists() && !root(&tag).exists() && !lock_path(&tag).exists());
    }

    #[test]
    fn a_domain_whose_owner_is_gone_is_stale() {
        let tag = tag(&format!("domainstale{}", std::process::id()));
        std::fs::create_dir_all(root(&tag)).unwrap();
        std::fs::write(root(&tag).join("left"), b"x").unwrap();
        // No process has pid u32::MAX - 1; the lock is free.
        std::fs::write(lock_path(&tag), format!("{}", u32::MAX - 1)).unwrap();
        let removed = remove_stale_domains();
        assert!(removed.runs >= 1 && removed.files >= 1);
        assert!(!root(&tag).exists() && !lock_path(&tag).exists());
    }

    #[test]
    fn an_unclaimed_domain_goes_once_no_node_file_is_left() {
        let tag = tag(&format!("domainunowned{}", std::process::id()));
        let shm = Path::new(SHM_DIR).join(format!("{}x.global_mgmt", shm_prefix(&tag)));
        std::fs::create_dir_all(root(&tag).join("nodes")).unwrap();
        std::fs::write(root(&tag).join("nodes/monitor"), b"x").unwrap();
        std::fs::write(&shm, b"x").unwrap();
        remove_stale_domains();
        assert!(shm.exists(), "a node file is left: it may be live");
        std::fs::remove_file(root(&tag).join("nodes/monitor")).unwrap();
        remove_stale_domains();
        assert!(!shm.exists() && !root(&tag).exists());
    }

    #[test]
    fn only_an_old_empty_segment_of_the_run_is_removed() {
        let run_id = format!("domainshm{}", std::process::id());
        let _domain = RunDomain::claim(&run_id).unwrap();
        let prefix = Path::new(SHM_DIR).join(shm_prefix(&tag(&run_id)));
        let empty = PathBuf::from(format!("{}empty.data", prefix.display()));
        let sized = PathBuf::from(format!("{}sized.data", prefix.display()));
        std::fs::write(&empty, b"").unwrap();
        std::fs::write(&sized, b"x").unwrap();
        let hour = std::time::Duration::from_secs(3600);
        let young = remove_unsized_segments(&run_id, hour);
        assert_eq!((young.removed, young.young), (0, 1), "too young");
        let old = remove_unsized_segments(&run_id, std::time::Duration::ZERO);
        assert_eq!((old.removed, old.young), (1, 0));
        assert!(!empty.exists() && sized.exists());
    }

    #[test]
    fn the_domain_config_names_the_run() {
        let tag = tag("run42x1f");
        assert_eq!(tag.len(), 12);
        assert_ne!(tag, super::tag("run42x1e"));
        let config = config("run42x1f").unwrap();
        assert_eq!(config.global.prefix.to_string(), format!("iox2_{tag}_"));
        assert!(holds(
            "run42x1f",
            &Path::new(SHM_DIR).join(format!("iox2_{tag}_x.data"))
        ));
        assert!(holds(
            "run42x1f",
            &Path::new(DOMAINS_DIR).join(&tag).join("nodes/n")
        ));
        assert!(!holds(
            "run42x1e",
            &Path::new(DOMAINS_DIR).join(&tag).join("nodes/n")
        ));
        let root = config.global.root_path().to_string();
        assert_eq!(root, format!("/tmp/iceoryx2/runs/{tag}/"));
        // The longest event socket: root, prefix, a 39-digit listener id, ".event".
        assert!(root.len() + 5 + 13 + 39 + 6 <= 107);
    }
}
