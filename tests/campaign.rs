//! `itire campaign`: the sweep's runs over run seeds × sensor-unit draws ×
//! roads, the shard/merge contract, bad files, and CI's accuracy gates on the
//! distribution (docs/campaigns.md).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const ITIRE: &str = env!("CARGO_BIN_EXE_itire");

fn itire(args: &[&str]) -> Output {
    Command::new(ITIRE).args(args).output().unwrap_or_else(|e| panic!("cannot start itire: {e}"))
}

fn ok(args: &[&str]) -> Vec<u8> {
    let out = itire(args);
    assert!(out.status.success(), "itire {args:?} failed: {}", String::from_utf8_lossy(&out.stderr));
    out.stdout
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("itire-campaign-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

/// LC at 30 and 80 km/h × 2 run seeds × 2 unit draws × 2 roads: 16 runs.
const SMALL: &str = "description = \"small\"\nmaneuvers = [\"lc\"]\nspeeds_kmh = [30, 80]\n\
                     [run_seeds]\ncount = 2\n[unit_draws]\ncount = 2\n[[road]]\n[[road]]\nfriction = 0.8\n";

#[test]
fn shards_merge_into_the_one_process_report_and_merge_names_missing_runs() {
    let dir = temp("shards");
    let file = write(&dir, "small.toml", SMALL);
    let whole = ok(&["campaign", &file, "--json", "--quiet"]);
    let mut parts = Vec::new();
    for i in 1..=3 {
        let part = dir.join(format!("part{i}.json"));
        std::fs::write(
            &part,
            ok(&["campaign", &file, "--json", "--quiet", "--jobs", "1", "--shard", &format!("{i}/3")]),
        )
        .unwrap();
        parts.push(part.display().to_string());
    }
    let mut args = vec!["merge", "--json"];
    args.extend(parts.iter().map(String::as_str));
    let merged = ok(&args);
    assert!(merged == whole, "merged parts differ from the one-process campaign");
    let report: serde_json::Value = serde_json::from_slice(&whole).unwrap();
    assert_eq!(report["runs_done"], 16);
    assert_eq!(report["draws"].as_array().unwrap().len(), 8);
    let band = &report["roads"][1]["bands"]["80"]["L1"]["fy"];
    assert_eq!(report["roads"][1]["road"], "mu0.8");
    assert!(band["p5"].as_f64().unwrap() <= band["p50"].as_f64().unwrap());
    assert!(band["p50"].as_f64().unwrap() <= band["p95"].as_f64().unwrap());

    // Two of three parts: the missing runs are named, by number and what they are.
    let out = itire(&["merge", "--json", &parts[0], &parts[2]]);
    assert!(out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("5 of 16 runs of the campaign are missing"), "{err}");
    assert!(err.contains("1 (lc at 80 km/h, seed 1, unit"), "{err}");
    // A part of another campaign is refused.
    let other = write(&dir, "other.toml", &SMALL.replace("count = 2\n[unit", "count = 3\n[unit"));
    let other_part = dir.join("other.json");
    std::fs::write(&other_part, ok(&["campaign", &other, "--json", "--quiet", "--shard", "1/6"])).unwrap();
    let out = itire(&["merge", &parts[0], other_part.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a part of the same campaign"));
    // A sweep part among campaign parts is refused by name.
    let sweep = dir.join("sweep.json");
    std::fs::write(&sweep, ok(&["sweep", "--maneuvers", "lc", "--speeds", "30", "--json"])).unwrap();
    let out = itire(&["merge", &parts[0], sweep.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("a sweep part among campaign parts"));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The base draw (run seed 1, the vehicle file's own units) is the sweep's
/// Table 1 bit for bit; another unit draw is other units.
#[test]
fn the_base_draw_is_the_sweep() {
    let dir = temp("base");
    let file = write(
        &dir,
        "c.toml",
        "maneuvers = [\"lc\", \"dlc\"]\nspeeds_kmh = [50, 80]\n[run_seeds]\ncount = 1\n[unit_draws]\ncount = 2\n",
    );
    let c: serde_json::Value =
        serde_json::from_slice(&ok(&["campaign", &file, "--json", "--quiet"])).unwrap();
    let s: serde_json::Value =
        serde_json::from_slice(&ok(&["sweep", "--maneuvers", "lc,dlc", "--speeds", "50,80", "--json"]))
            .unwrap();
    let draws = c["draws"].as_array().unwrap();
    assert_eq!(draws[0]["unit_seed"], 2019);
    assert_eq!(draws[0]["table1"], s["table1"], "the base draw's Table 1 is the sweep's");
    assert_eq!(draws[0]["table3"], s["table3"]);
    assert_ne!(draws[1]["table1"], s["table1"], "another unit draw is another car");
    // The tidy CSV and the summary.
    let out = dir.join("out");
    ok(&["campaign", &file, "--quiet", "--out", out.to_str().unwrap()]);
    let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(
        rows[0],
        "run,road,friction,run_seed,unit_seed,maneuver,speed_kmh,wheel,quantity,e,rms,samples,estimates"
    );
    assert_eq!(rows.len(), 1 + 8 * 4 * 4, "one row per run × wheel × quantity");
    assert!(rows[1].starts_with("0,vehicle,,1,2019,lc,50,L1,alpha,0."), "{}", rows[1]);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let b = &summary["roads"][0]["bands"]["80"]["R2"]["fz"];
    assert_eq!(b["n"], 2);
    assert!(b["share_under_seed_worst"].as_f64().unwrap() <= 1.0);
    for q in ["alpha", "fz", "fx", "fy"] {
        let png = std::fs::read(out.join(format!("boxplot-{q}.png"))).unwrap();
        assert!(png.starts_with(b"\x89PNG") && png.len() > 5000, "{q}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_campaign_files_name_file_line_and_field() {
    let dir = temp("bad");
    let cases = [
        ("[run_seeds]\ncount = 0\n[unit_draws]\ncount = 1\n", ":2", "run_seeds.count"),
        ("maneuvers = [\"nosuch\"]\n[run_seeds]\ncount = 1\n[unit_draws]\ncount = 1\n", "", "nosuch"),
        (
            "[run_seeds]\ncount = 1\n[unit_draws]\ncount = 1\n[[road]]\ntable = \"wet.csv\"\n",
            ":6",
            "road.table",
        ),
        ("[run_seeds]\ncount = 1\n", "", "unit_draws"),
    ];
    for (i, (text, line, field)) in cases.into_iter().enumerate() {
        let file = write(&dir, &format!("bad{i}.toml"), text);
        let out = itire(&["campaign", &file]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{text}: {err}");
        assert!(
            err.contains(field) && (line.is_empty() || err.contains(&format!("bad{i}.toml{line}"))),
            "{text}: {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
    // A percentile gate is for campaigns: a sweep refuses it.
    let gate = write(&dir, "g.toml", "percentile = 90\n[[limit]]\nfx = 1.0\n");
    let out = itire(&["sweep", "--maneuvers", "lc", "--speeds", "30", "--gate", &gate]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("campaign"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
