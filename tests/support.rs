//! Shared helpers for the workspace integration tests.

// Link every plugin so their typetag registrations are present.
use horde_cartpole as _;
use horde_gridworld as _;
use horde_mountain_car as _;
use horde_potentials as _;

/// The workspace root (for locating fixtures and shipped configs).
pub fn workspace_root() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(|p| p.to_path_buf())
        .unwrap_or_default()
}
