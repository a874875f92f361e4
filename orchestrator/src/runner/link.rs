//! A run's link to its remote hosts: opened with the run's keys before any process starts, and
//! announced on the terminal with what each remote host needs to join.

use crate::contract::remote::LinkSecurityReport;
use crate::errln;
use crate::processes::launch::LaunchPlan;
use crate::processes::remote::{assignment_template, LinkFolders, RemoteLink, RemoteRun};
use crate::runner::{RunError, RunFolder, RunOptions};
use std::path::Path;

/// Opens the run's link and, unless the remote commands are started here, says how remote
/// hosts join it.
pub(crate) fn open_link(
    r: &RemoteRun,
    plan: &LaunchPlan,
    scenario_text: &str,
    opts: &RunOptions,
    out: &Path,
    folder: &RunFolder,
) -> Result<RemoteLink, RunError> {
    let template = assignment_template(
        &plan.run_id,
        scenario_text,
        plan.agents_per_process,
        opts.null_controller,
    );
    let slots = plan
        .remote_processes
        .iter()
        .map(|&h| (h, plan.process_ids(h)))
        .collect();
    let folders = LinkFolders {
        out,
        status_dir: &folder.status_dir,
    };
    let link = RemoteLink::open(r, template, slots, &folders)?;
    if !r.launch_here {
        announce(&r.link, link.security());
    }
    Ok(link)
}

fn announce(endpoint: &str, security: &LinkSecurityReport) {
    match &security.ca_fingerprint {
        Some(fingerprint) => {
            errln!("link: TLS with mutual authentication on {endpoint}, authority {fingerprint}");
            for file in &security.remote_credentials {
                errln!(
                    "  on its remote host: orchestrator agents --connect {endpoint} --credentials {}",
                    file.display()
                );
            }
        }
        None => errln!("link: INSECURE plain TCP on {endpoint} (loopback only)"),
    }
}
