//! No file of a run is writable by other users: iceoryx2 makes its node-counter segment
//! world-writable, and a local user writing into it broke the run's next node.

use std::os::unix::fs::PermissionsExt;

use wire::Run;

fn unique_id(tag: &str) -> String {
    format!("perm-{tag}-{}", std::process::id())
}

#[test]
fn no_file_of_a_run_is_writable_by_other_users() {
    let run = Run::new(&unique_id("a"), 2).expect("a run");
    let node = run
        .node(&wire::NodeRole::Tool("probe".to_owned()))
        .expect("a node");
    let files = wire::leftover_files(run.config(), &run.prefix());
    assert!(
        files
            .iter()
            .any(|p| p.to_string_lossy().ends_with("global_mgmt")),
        "the run has its node-counter segment: {files:?}"
    );
    for path in &files {
        let meta = std::fs::symlink_metadata(path).expect("metadata");
        if meta.file_type().is_file() {
            let mode = meta.permissions().mode();
            assert_eq!(mode & 0o022, 0, "{} is mode {mode:o}", path.display());
        }
    }
    // As another user: opening the counter for writing is refused.
    // Safety: getuid has no preconditions.
    if unsafe { libc::getuid() } == 0 {
        let counter = files
            .iter()
            .find(|p| p.to_string_lossy().ends_with("global_mgmt"))
            .expect("the counter");
        let status = std::process::Command::new("setpriv")
            .args([
                "--reuid=65534",
                "--regid=65534",
                "--clear-groups",
                "sh",
                "-c",
            ])
            .arg(format!("printf x >> '{}'", counter.display()))
            .status();
        if let Ok(status) = status {
            assert!(
                !status.success(),
                "user nobody wrote into {}",
                counter.display()
            );
        }
    }
    drop(node);
    wire::close_run(run.config(), &run.prefix()).expect("close the run");
}
