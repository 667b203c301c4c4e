//! A campaign on a real Slurm cluster: a one-node cluster on localhost
//! (tests/slurm/cluster.sh: munged with a key made on the spot, slurmctld,
//! slurmd; Debian `slurm-wlm` and `munge`, installed by `.ci/run`), the
//! campaign's shards submitted as a job array, a merge job that depends on
//! the array (`afterok`), and the merged JSON equal to the one-process JSON
//! byte for byte (docs/scale-out.md). The cluster is stopped at the end and on
//! failure. A cluster that does not start fails the test with the reason.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

const ITIRE: &str = env!("CARGO_BIN_EXE_itire");
const SHARDS: usize = 4;

/// The cluster under a folder, stopped when dropped (a failed assertion too).
struct Cluster {
    dir: PathBuf,
}

impl Cluster {
    fn script() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/slurm/cluster.sh")
    }
    fn start(dir: &Path) -> Cluster {
        let out = Command::new("bash")
            .arg(Self::script())
            .arg("start")
            .arg(dir)
            .output()
            .unwrap_or_else(|e| panic!("cannot run {}: {e}", Self::script().display()));
        assert!(
            out.status.success(),
            "the local Slurm cluster did not start ({}):\n{}{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        Cluster { dir: dir.to_path_buf() }
    }
    fn conf(&self) -> PathBuf {
        self.dir.join("slurm.conf")
    }
    /// A Slurm client command of this cluster.
    fn client(&self, name: &str) -> Command {
        let mut c = Command::new(name);
        c.env("SLURM_CONF", self.conf());
        c
    }
    fn submit(&self, args: &[&str]) -> String {
        let out = self.client("sbatch").arg("--parsable").args(args).output().expect("sbatch");
        assert!(out.status.success(), "sbatch {args:?} failed: {}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8_lossy(&out.stdout).trim().split(';').next().unwrap_or_default().to_string()
    }
    /// Waits until job `id` (every task of an array) has left the queue.
    fn wait(&self, id: &str, limit: Duration) {
        let start = Instant::now();
        loop {
            let out =
                self.client("squeue").args(["-h", "-j", id, "-o", "%i %T %r"]).output().expect("squeue");
            let queued = String::from_utf8_lossy(&out.stdout).trim().to_string();
            if out.status.success() && queued.is_empty() {
                return;
            }
            assert!(
                start.elapsed() < limit,
                "job {id} still queued after {limit:?}: {queued}\n{}",
                self.logs()
            );
            std::thread::sleep(Duration::from_millis(500));
        }
    }
    /// The state Slurm gives a finished job.
    fn state(&self, id: &str) -> String {
        let out = self.client("scontrol").args(["show", "job", id]).output().expect("scontrol");
        let text = String::from_utf8_lossy(&out.stdout);
        text.split_whitespace().filter_map(|w| w.strip_prefix("JobState=")).collect::<Vec<_>>().join(",")
    }
    fn logs(&self) -> String {
        let mut s = String::new();
        for name in ["slurmctld.log", "slurmd.log"] {
            let text = std::fs::read_to_string(self.dir.join(name)).unwrap_or_default();
            let tail: Vec<&str> = text.lines().rev().take(15).collect();
            s.push_str(&format!("--- {name}\n{}\n", tail.into_iter().rev().collect::<Vec<_>>().join("\n")));
        }
        s
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = Command::new("bash").arg(Self::script()).arg("stop").arg(&self.dir).status();
    }
}

#[test]
fn a_campaign_as_a_slurm_job_array_merges_to_the_one_process_json() {
    let dir = std::env::temp_dir().join(format!("itire-slurm-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("parts")).unwrap();
    std::fs::create_dir_all(dir.join("logs")).unwrap();
    // 8 runs: LC at two speeds × 2 run seeds × 2 unit draws (one span-checked).
    let campaign = dir.join("small.toml");
    std::fs::write(
        &campaign,
        "description = \"slurm test\"\nmaneuvers = [\"lc\"]\nspeeds_kmh = [30, 80]\n\
         [run_seeds]\ncount = 2\n[unit_draws]\ncount = 2\n",
    )
    .unwrap();
    let whole =
        Command::new(ITIRE).arg("campaign").arg(&campaign).args(["--json", "--quiet"]).output().unwrap();
    assert!(whole.status.success(), "one-process campaign: {}", String::from_utf8_lossy(&whole.stderr));

    let cluster = Cluster::start(&dir.join("cluster"));
    let script = dir.join("campaign.sbatch");
    std::fs::write(
        &script,
        format!(
            "#!/bin/bash\n#SBATCH --job-name=itire-campaign\n#SBATCH --cpus-per-task=1\n\
             exec {ITIRE} campaign {} --jobs 1 --quiet --json --shard \"$SLURM_ARRAY_TASK_ID/{SHARDS}\" \
             > {}/parts/part-$SLURM_ARRAY_TASK_ID.json\n",
            campaign.display(),
            dir.display()
        ),
    )
    .unwrap();
    let array = format!("--array=1-{SHARDS}");
    let logs = format!("--output={}/logs/%A_%a.log", dir.display());
    let chdir = format!("--chdir={}", dir.display());
    let shards = cluster.submit(&[&array, &logs, &chdir, script.to_str().unwrap()]);
    let merge_cmd =
        format!("{ITIRE} merge {}/parts/part-*.json --json > {}/merged.json", dir.display(), dir.display());
    let dependency = format!("--dependency=afterok:{shards}");
    let merge_log = format!("--output={}/logs/merge.log", dir.display());
    let merge = cluster.submit(&[&dependency, &merge_log, &chdir, "--wrap", &merge_cmd]);
    cluster.wait(&merge, Duration::from_secs(600));
    let state = cluster.state(&merge);
    let merged = std::fs::read(dir.join("merged.json")).unwrap_or_default();
    let log = std::fs::read_to_string(dir.join("logs/merge.log")).unwrap_or_default();
    assert!(state.contains("COMPLETED"), "merge job {merge}: {state}\n{log}\n{}", cluster.logs());
    for i in 1..=SHARDS {
        let part = dir.join(format!("parts/part-{i}.json"));
        assert!(part.is_file(), "no {}", part.display());
    }
    assert!(String::from_utf8_lossy(&merged).contains("\"campaign\""), "not a campaign report: {log}");
    assert!(
        merged == whole.stdout,
        "the merged Slurm parts differ from the one-process campaign ({} and {} bytes)",
        merged.len(),
        whole.stdout.len()
    );
    drop(cluster);
    std::fs::remove_dir_all(&dir).unwrap();
}
