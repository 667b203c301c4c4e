//! Hostile input through the real binary: a failed
//! standard output, huge or endless files, absurd counts and resolutions,
//! files that are not text. Each exits with its class's code
//! (docs/exit-codes.md) and a message naming what is wrong; none panics.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn itire(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_itire")).args(args).output().expect("run itire")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Exit code `code` and a message holding every one of `needles`, no panic.
fn expect(out: &Output, code: i32, needles: &[&str]) {
    let err = stderr(out);
    assert_eq!(out.status.code(), Some(code), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    for n in needles {
        assert!(err.contains(n), "`{n}` not in: {err}");
    }
}

fn scratch(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("itire-hostile-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn vehicle_file(name: &str) -> String {
    format!("{ROOT}/vehicles/{name}")
}

/// The built-in vehicle file, edited, beside copies of its tire files, with
/// its estimator folder pointing at the built-in one.
fn edited_vehicle(dir: &Path, edit: impl Fn(&str) -> String) -> PathBuf {
    for f in ["f3_front.tir", "f3_rear.tir"] {
        std::fs::copy(vehicle_file(f), dir.join(f)).unwrap();
    }
    let text = std::fs::read_to_string(vehicle_file("f3.toml")).unwrap();
    let text = text.replace("dir = \"f3/estimator\"", &format!("dir = \"{ROOT}/vehicles/f3/estimator\""));
    let path = dir.join("car.toml");
    std::fs::write(&path, edit(&text)).unwrap();
    path
}

fn with_stdout(args: &[&str], stdout: Stdio) -> Output {
    Command::new(env!("CARGO_BIN_EXE_itire"))
        .args(args)
        .stdout(stdout)
        .stderr(Stdio::piped())
        .output()
        .expect("run itire")
}

#[cfg(target_os = "linux")]
#[test]
fn a_full_stdout_is_an_error_not_a_panic() {
    let tir = vehicle_file("f3_front.tir");
    for args in [
        vec!["tire", &tir, "--fz", "1000", "--json"],
        vec!["tire", &tir, "--fz", "1000"],
        vec!["run", "lc", "--speed-kmh", "30", "--json"],
        vec!["sweep", "--maneuvers", "lc", "--speeds", "30", "--json"],
    ] {
        let full = std::fs::OpenOptions::new().write(true).open("/dev/full").unwrap();
        let out = with_stdout(&args, Stdio::from(full));
        expect(&out, 4, &["standard output", "No space left on device"]);
    }
}

#[test]
fn a_closed_pipe_ends_quietly() {
    for args in [&["run", "lc", "--speed-kmh", "30", "--json"][..], &["run", "lc", "--speed-kmh", "30"]] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_itire"))
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // The reader goes away before the run prints (it simulates first).
        drop(child.stdout.take());
        let out = child.wait_with_output().unwrap();
        assert_eq!(out.status.code(), Some(141), "{args:?}: {}", stderr(&out));
        assert!(stderr(&out).is_empty(), "{args:?}: not quiet: {}", stderr(&out));
    }
}

#[test]
fn jobs_are_capped() {
    let out = itire(&["sweep", "--jobs", "100000", "--maneuvers", "lc", "--speeds", "30"]);
    expect(&out, 2, &["--jobs 100000", "1 ..= 256"]);
}

#[test]
fn a_tire_output_that_is_not_finite_exits_3_as_in_the_car() {
    let dir = scratch("tir");
    let base = std::fs::read_to_string(vehicle_file("f3_front.tir")).unwrap();
    let path = dir.join("ssz1.tir");
    let edited = base.replace("SSZ1                     = 0", "SSZ1                     = 1e308");
    assert_ne!(edited, base);
    std::fs::write(&path, edited).unwrap();
    for json in [true, false] {
        let mut args =
            vec!["tire", path.to_str().unwrap(), "--fz", "1000", "--kappa", "0.05", "--alpha", "0.05"];
        if json {
            args.push("--json");
        }
        let out = itire(&args);
        expect(&out, 3, &["ssz1.tir", "Mz = "]);
        assert!(out.stdout.is_empty(), "a result was printed: {}", String::from_utf8_lossy(&out.stdout));
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_sensor_without_the_extractors_gauges_is_warned_of() {
    let dir = scratch("gauge");
    let path = edited_vehicle(&dir, |t| {
        format!(
            "{t}\n[[sensor.layout.gauges]]\nname = \"only\"\norientation = \"circumferential\"\nrole = \"x\"\n"
        )
    });
    let out = itire(&["run", "lc", "--speed-kmh", "30", "--vehicle", path.to_str().unwrap()]);
    let err = stderr(&out);
    assert!(out.status.success(), "{err}");
    for w in ["L1", "R1", "L2", "R2"] {
        assert!(err.contains(&format!("warning: {w}: no estimate")), "{w}: {err}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[cfg(unix)]
#[test]
fn endless_files_are_refused_at_the_size_cap() {
    let engine = format!("{ROOT}/vehicles/f3/estimator/front/alpha.fis");
    for args in [
        vec!["run", "/dev/zero"],
        vec!["run", "lc", "--vehicle", "/dev/zero"],
        vec!["tire", "/dev/zero", "--fz", "1000"],
        vec!["fuzzy", "eval", &engine, "--inputs", "/dev/zero"],
    ] {
        let out = itire(&args);
        expect(&out, 2, &["/dev/zero", "larger than 64 MiB"]);
    }
}

#[test]
fn resolutions_and_rows_are_capped() {
    let dir = scratch("resolution");
    let fll = dir.join("huge.fll");
    let text = std::fs::read_to_string(shared("fuzzylite-examples/tipper.fll")).unwrap();
    let (at, _) = text.lines().enumerate().find(|(_, l)| l.trim_start().starts_with("defuzzifier:")).unwrap();
    let edited: Vec<String> = text
        .lines()
        .enumerate()
        .map(|(i, l)| if i == at { "  defuzzifier: Centroid 1000000000000".into() } else { l.to_string() })
        .collect();
    std::fs::write(&fll, edited.join("\n")).unwrap();
    let csv = dir.join("in.csv");
    std::fs::write(&csv, "service,food\n5,5\n").unwrap();
    let out = itire(&["fuzzy", "eval", fll.to_str().unwrap(), "--inputs", csv.to_str().unwrap()]);
    expect(&out, 2, &[&format!("huge.fll:{}: field `defuzzifier`", at + 1), "1 ..= 100000"]);
    let tipper = shared("fuzzylite-examples/tipper.fll");
    let tipper = tipper.to_str().unwrap();
    let out = itire(&[
        "fuzzy",
        "eval",
        tipper,
        "--inputs",
        csv.to_str().unwrap(),
        "--defuzz",
        "midpoint:1000000000",
    ]);
    expect(&out, 2, &["--defuzz", "1 ..= 100000"]);
    let out = itire(&["fuzzy", "bench", tipper, "--rows", "100000000000"]);
    expect(&out, 2, &["--rows 100000000000", "1 ..= 1000000"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_estimator_folder_that_holds_none_is_refused() {
    let dir = scratch("estimator");
    for to in ["f3/estimatr", "car.toml"] {
        let path = edited_vehicle(&dir, |t| {
            t.replace(&format!("dir = \"{ROOT}/vehicles/f3/estimator\""), &format!("dir = \"{to}\""))
        });
        let line =
            std::fs::read_to_string(&path).unwrap().lines().position(|l| l.starts_with("dir =")).unwrap() + 1;
        for args in [vec!["run", "lc"], vec!["sweep", "--maneuvers", "lc", "--speeds", "30"]] {
            let mut args = args.clone();
            args.extend(["--vehicle", path.to_str().unwrap()]);
            let out = itire(&args);
            expect(&out, 2, &[&format!("car.toml:{line}: field `estimator.dir`"), "no estimator in", to]);
        }
    }
    // No [estimator] section: `run` runs without one, saying so; `sweep`, which scores estimates, refuses.
    let path = edited_vehicle(&dir, |t| t[..t.find("[estimator]").unwrap()].to_string());
    let out = itire(&["run", "lc", "--speed-kmh", "30", "--vehicle", path.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stderr(&out).contains("has no [estimator] section"), "{}", stderr(&out));
    let out = itire(&["sweep", "--maneuvers", "lc", "--speeds", "30", "--vehicle", path.to_str().unwrap()]);
    expect(&out, 2, &["car.toml", "no [estimator] section"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_plot_that_cannot_be_written_names_its_file_and_leaves_no_temp_file() {
    let dir = scratch("plots");
    // A folder where the figure goes: the rename into place fails.
    std::fs::create_dir_all(dir.join("sweep_30kmh.png/x")).unwrap();
    let out =
        itire(&["sweep", "--maneuvers", "lc", "--speeds", "30", "--json", "--plots", dir.to_str().unwrap()]);
    expect(&out, 4, &["sweep_30kmh.png", "cannot write"]);
    let names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["sweep_30kmh.png"], "a temp file was left");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A file under `shared/data/`: `../shared` beside the checkout (CI), else `/work/shared`.
fn shared(name: &str) -> PathBuf {
    let beside = Path::new(ROOT).join("../shared/data").join(name);
    if beside.is_file() { beside } else { PathBuf::from("/work/shared/data").join(name) }
}

#[test]
fn bytes_that_are_not_utf8_are_named_by_line_and_offset() {
    let dir = scratch("utf8");
    let tipper_fll = std::fs::read_to_string(shared("fuzzylite-examples/tipper.fll")).unwrap();
    let tipper_fis = std::fs::read_to_string(shared("fuzzylite-examples/tipper.fis")).unwrap();
    let vehicle = std::fs::read_to_string(vehicle_file("f3.toml")).unwrap();
    let maneuver = std::fs::read_to_string(format!("{ROOT}/maneuvers/lc.toml")).unwrap();
    let tir = std::fs::read_to_string(vehicle_file("f3_front.tir")).unwrap();
    let csv = dir.join("in.csv");
    std::fs::write(&csv, "service,food\n5,5\n").unwrap();
    // (file name, its text, the command that reads it)
    let cases: [(&str, &str, Vec<String>); 6] = [
        (
            "e.fll",
            &tipper_fll,
            vec!["fuzzy".into(), "eval".into(), "@".into(), "--inputs".into(), csv_s(&csv)],
        ),
        (
            "e.fis",
            &tipper_fis,
            vec!["fuzzy".into(), "eval".into(), "@".into(), "--inputs".into(), csv_s(&csv)],
        ),
        ("v.toml", &vehicle, vec!["run".into(), "lc".into(), "--vehicle".into(), "@".into()]),
        ("m.toml", &maneuver, vec!["run".into(), "@".into()]),
        ("t.tir", &tir, vec!["tire".into(), "@".into(), "--fz".into(), "1000".into()]),
        (
            "in2.csv",
            "service,food\n5,5\n6,6\n",
            vec![
                "fuzzy".into(),
                "eval".into(),
                shared("fuzzylite-examples/tipper.fll").to_string_lossy().into_owned(),
                "--inputs".into(),
                "@".into(),
            ],
        ),
    ];
    for (name, text, args) in cases {
        // A Latin-1 byte on line 3.
        let mut lines: Vec<Vec<u8>> = text.lines().map(|l| l.as_bytes().to_vec()).collect();
        lines[2].push(0xe9);
        let offset = lines[0].len() + lines[1].len() + 2 + lines[2].len() - 1;
        let path = dir.join(name);
        std::fs::write(&path, lines.join(&b'\n')).unwrap();
        let args: Vec<String> = args.into_iter().map(|a| if a == "@" { csv_s(&path) } else { a }).collect();
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let out = itire(&args);
        expect(&out, 2, &[&format!("{name}:3: not UTF-8 text: byte 0xe9 at byte offset {offset}")]);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

fn csv_s(p: &Path) -> String {
    p.to_string_lossy().into_owned()
}

#[test]
fn engine_files_take_a_bom_and_any_line_ending() {
    use itire::estimator::fuzzy::{fis, fll};
    let dir = scratch("endings");
    for name in ["tipper.fll", "tipper.fis"] {
        let path = shared(&format!("fuzzylite-examples/{name}"));
        let text = std::fs::read_to_string(&path).unwrap();
        let parse = |t: &str| {
            let p = dir.join(name);
            std::fs::write(&p, t).unwrap();
            if name.ends_with("fll") { fll::read(&p) } else { fis::read(&p) }
                .unwrap_or_else(|e| panic!("{name}: {e}"))
        };
        let plain = parse(&text);
        assert_eq!(parse(&format!("\u{feff}{text}")), plain, "{name} with a BOM");
        assert_eq!(parse(&text.replace('\n', "\r\n")), plain, "{name} with CR LF");
        assert_eq!(parse(&text.replace('\n', "\r")), plain, "{name} with CR alone");
        // Line numbers count a lone CR as a line end.
        let lines: Vec<&str> = text.lines().collect();
        let at = lines.iter().position(|l| l.contains("Range=") || l.contains("range:")).unwrap();
        let bad: Vec<String> = lines
            .iter()
            .enumerate()
            .map(|(i, l)| if i == at { l.replace('0', "zero") } else { l.to_string() })
            .collect();
        let p = dir.join(name);
        std::fs::write(&p, bad.join("\r")).unwrap();
        let e = if name.ends_with("fll") { fll::read(&p) } else { fis::read(&p) }.unwrap_err();
        assert!(e.to_string().contains(&format!("{name}:{}:", at + 1)), "{e}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn engine_structure_errors_name_a_line() {
    use itire::estimator::fuzzy::{fis, fll};
    let fis_text = std::fs::read_to_string(shared("fuzzylite-examples/tipper.fis")).unwrap();
    // [Input1] renumbered [Input3]: [Input1] is missing; the error points at NumInputs.
    let renumbered = fis_text.replacen("[Input1]", "[Input3]", 1).replacen("NumInputs=2", "NumInputs=3", 1);
    let line = renumbered.lines().position(|l| l.starts_with("NumInputs")).unwrap() + 1;
    let e = fis::parse(&renumbered, Path::new("t.fis")).unwrap_err().to_string();
    assert!(e.contains(&format!("t.fis:{line}:")) && e.contains("[Input1] is missing"), "{e}");
    // A section number that would size a table of billions is refused, not allocated.
    let huge = fis_text.replacen("[Input1]", "[Input99999999999]", 1);
    let e = fis::parse(&huge, Path::new("t.fis")).unwrap_err().to_string();
    assert!(e.contains("[Input99999999999]") && e.contains("at most 1024"), "{e}");

    let fll_text = std::fs::read_to_string(shared("fuzzylite-examples/tipper.fll")).unwrap();
    let twice = fll_text.replacen("OutputVariable: tip", "OutputVariable: food", 1);
    let line = twice.lines().position(|l| l.starts_with("OutputVariable")).unwrap() + 1;
    let e = fll::parse(&twice, Path::new("t.fll")).unwrap_err().to_string();
    assert!(e.contains(&format!("t.fll:{line}:")) && e.contains("`food` is used twice"), "{e}");
}

#[test]
fn a_huge_bad_value_is_not_echoed_whole() {
    let dir = scratch("long");
    let path = dir.join("long.toml");
    let maneuver = std::fs::read_to_string(format!("{ROOT}/maneuvers/lc.toml")).unwrap();
    let mut lines: Vec<String> = maneuver.lines().map(String::from).collect();
    lines.insert(0, format!("bogus_{} = 1", "x".repeat(1 << 20)));
    std::fs::write(&path, lines.join("\n")).unwrap();
    let out = itire(&["run", path.to_str().unwrap()]);
    expect(&out, 2, &["long.toml"]);
    assert!(out.stderr.len() < 2000, "{} bytes of message", out.stderr.len());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn help_lists_the_exit_codes() {
    let out = itire(&["--help"]);
    let text = String::from_utf8_lossy(&out.stdout);
    for line in [
        "1    an accuracy gate failed",
        "2    bad input",
        "3    the simulation blew up",
        "4    an output",
        "141",
    ] {
        assert!(text.contains(line), "`{line}` not in --help");
    }
}
