//! The .tir reader: syntax variants, raw keys, defaults, version dispatch and
//! the errors for bad files.

use crate::common::*;
use itire::tire::{MagicFormula, MfOptions, MfVersion, RawValue, RelaxModel, Side, TireParams};
use std::path::Path;

fn parse_err(text: &str) -> itire::InputError {
    match TireParams::parse(text, Path::new("/data/bad.tir")) {
        Ok(_) => panic!("expected an error"),
        Err(e) => e,
    }
}

fn line_of(text: &str, key: &str) -> usize {
    text.lines()
        .position(|l| l.split('=').next().is_some_and(|k| k.trim().eq_ignore_ascii_case(key)))
        .expect("key in text")
        + 1
}

#[test]
fn reads_all_reference_files() {
    for (name, version, fnomin) in [
        ("FSAE_Defaults.tir", MfVersion::Mf61, 800.0),
        ("car145_70R13.tir", MfVersion::Mf62, 4000.0),
        ("fsae190_50R10.tir", MfVersion::Mf62, 6000.0),
    ] {
        let p = TireParams::from_file(&shared_tir(name)).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(p.version, version, "{name}");
        assert_eq!(p.fnomin, fnomin, "{name}");
        assert_eq!(p.relax, RelaxModel::Structural);
        assert_eq!(p.side, Side::Left);
        assert!(p.raw.len() > 150, "{name}: {} raw entries", p.raw.len());
    }
    let p = TireParams::from_file(&shared_tir("car145_70R13.tir")).unwrap();
    assert_eq!(p.c.q_v1, 7.724e-4);
    assert_eq!(p.c.phx1, 2.1585e-4);
    assert_eq!(p.rim_radius, 0.165);
    assert_eq!(p.c.kpumin, -1.5);
}

#[test]
fn unknown_keys_are_kept_with_line_numbers() {
    let text = read(&shared_tir("FSAE_Defaults.tir"));
    let p = parse(&text);
    // Lower-case unknown key in the shared copy, and unused known sections.
    let e = p.raw_value("friction_scaling_x").expect("kept");
    assert_eq!(e.line, line_of(&text, "friction_scaling_x"));
    assert_eq!(e.section, "SCALING_COEFFICIENTS");
    assert_eq!(e.value, RawValue::Number(1.0));
    let e = p.raw_value("ELLIPS_ORDER").unwrap();
    assert_eq!(e.value, RawValue::Number(1.8));
    let e = p.raw_value("FILE_FORMAT").unwrap();
    assert_eq!(e.value, RawValue::Text("ASCII".into()));
    assert_eq!(e.section, "MDI_HEADER");
    // [UNITS] MASS = 'kg' does not clobber [INERTIA] MASS.
    assert_eq!(p.mass, 5.04);
}

#[test]
fn crlf_any_case_tabs_and_comments_parse_the_same() {
    let text = fsae_original_text();
    let reference = parse(&text);
    let mangled: String = text
        .lines()
        .map(|l| {
            // lower-case keys, tabs around '=', a trailing comment, CRLF.
            let l = match l.find('=') {
                Some(eq) if !l.trim_start().starts_with('$') => {
                    format!("\t{}\t=\t{}  ", l[..eq].trim().to_ascii_lowercase(), l[eq + 1..].trim())
                }
                _ => l.to_string(),
            };
            format!("{l}\r\n")
        })
        .collect();
    let mangled = format!("\u{feff}! a comment line\r\n$--- separator\r\n{mangled}");
    let p = parse(&mangled);
    assert_eq!(p.c, reference.c);
    assert_eq!((p.fnomin, p.inflpres, p.unloaded_radius, p.fittyp), (1000.0, 85000.0, 0.26, 61));
    let mf = MagicFormula::new(p, MfOptions::default());
    let out = mf.eval(&point(800.0, -0.1, 0.1, 0.02), false);
    assert!((out.fy - GOLDEN[4].5).abs() < GOLDEN_TOL);
}

#[test]
fn fortran_exponents_and_quotes() {
    let text = set_key(&fsae_original_text(), "PDX1", "2.5D+00");
    assert_eq!(parse(&text).c.pdx1, 2.5);
    let text = set_key(&fsae_original_text(), "TYRESIDE", "\"Right\"");
    let p = parse(&text);
    assert_eq!(p.side, Side::Right);
    assert!(p.needs_mirror(Side::Left) && !p.needs_mirror(Side::Right));
}

#[test]
fn scaling_factors_default_to_one_and_coefficients_to_zero() {
    let mut text = fsae_original_text();
    for k in ["LMUX", "LMUY", "LKY", "LFZO", "LTR", "RBX1", "PDX2", "QSX4"] {
        text = remove_key(&text, k);
    }
    let p = parse(&text);
    assert_eq!((p.c.lmux, p.c.lmuy, p.c.lky, p.c.lfzo, p.c.ltr), (1.0, 1.0, 1.0, 1.0, 1.0));
    assert_eq!((p.c.rbx1, p.c.pdx2, p.c.qsx4), (0.0, 0.0, 0.0));
    assert_eq!(p.c.lmuv, 0.0);
    // Removing RBX1 removes the combined-slip reduction of Fx: Fx = Fx0.
    let mf = MagicFormula::new(p, MfOptions::default());
    let i = point(1000.0, 0.05, 0.05, 0.0);
    assert_eq!(mf.eval(&i, false).fx, mf.pure_slip(&i, false).0);
}

#[test]
fn missing_required_key_names_file_line_and_key() {
    let text = remove_key(&fsae_original_text(), "PKY1");
    let e = parse_err(&text);
    assert_eq!(e.field.as_deref(), Some("PKY1"));
    assert_eq!(e.line, Some(text.lines().count()));
    let msg = e.to_string();
    assert!(msg.contains("/data/bad.tir") && msg.contains("PKY1") && msg.contains("missing"), "{msg}");
    for k in [
        "FNOMIN",
        "UNLOADED_RADIUS",
        "PCX1",
        "PDX1",
        "PKX1",
        "PCY1",
        "PDY1",
        "NOMPRES",
        "LATERAL_STIFFNESS",
        "QDZ1",
    ] {
        let e = parse_err(&remove_key(&fsae_original_text(), k));
        assert_eq!(e.field.as_deref(), Some(k), "{e}");
    }
}

#[test]
fn bad_number_names_its_line() {
    let text = set_key(&fsae_original_text(), "PDY1", "3.0.1");
    let e = parse_err(&text);
    assert_eq!(e.field.as_deref(), Some("PDY1"));
    assert_eq!(e.line, Some(line_of(&text, "PDY1")));
    assert!(e.to_string().contains("3.0.1"), "{e}");
    // A quoted value where a number is needed, and a non-finite one.
    for bad in ["'3'", "nan", "inf", "abc"] {
        let e = parse_err(&set_key(&fsae_original_text(), "PKX1", bad));
        assert_eq!(e.field.as_deref(), Some("PKX1"), "{bad}: {e}");
    }
    // A known key missing its `=`.
    let text = fsae_original_text().replace("PCY1                     =", "PCY1                      ");
    let e = parse_err(&text);
    assert_eq!(e.field.as_deref(), Some("PCY1"), "{e}");
}

#[test]
fn unsupported_fittyp_is_rejected() {
    for v in ["52", "5", "0", "61.5", "'61'"] {
        let text = set_key(&fsae_original_text(), "FITTYP", v);
        let e = parse_err(&text);
        assert_eq!(e.field.as_deref(), Some("FITTYP"), "{v}: {e}");
        assert_eq!(e.line, Some(line_of(&text, "FITTYP")));
    }
    let e = parse_err(&remove_key(&fsae_original_text(), "FITTYP"));
    assert_eq!(e.field.as_deref(), Some("FITTYP"));
}

#[test]
fn truncated_files_report_the_missing_key() {
    let text = fsae_original_text();
    let n = text.lines().count();
    let before_aligning = line_of(&text, "QBZ1") - 1;
    for cut in [1, 20, 60, 75, n / 2, before_aligning] {
        let head: String = text.lines().take(cut).map(|l| format!("{l}\n")).collect();
        let e = parse_err(&head);
        assert!(e.field.is_some(), "cut {cut}: {e}");
        assert_eq!(e.line, Some(cut), "cut {cut}: {e}");
        assert!(e.to_string().contains("bad.tir"), "{e}");
    }
    // Cut in the middle of a line.
    let at = text.find("PCX1").unwrap();
    let cut = &text[..at + "PCX1                     =".len()];
    let e = parse_err(cut);
    assert_eq!(e.field.as_deref(), Some("PCX1"));
    assert_eq!(e.line, Some(cut.lines().count()));
    // Only the turn-slip section (unused) may be missing.
    let at = text.find("[TURNSLIP_COEFFICIENTS]").unwrap();
    assert!(TireParams::parse(&text[..at], Path::new("x.tir")).is_ok());
    let n_cut = text[..at].lines().count();
    assert!(n_cut + 15 < n);
    // An empty file.
    assert_eq!(parse_err("").field.as_deref(), Some("FITTYP"));
}

#[test]
fn non_si_units_are_rejected() {
    let text = fsae_original_text().replace("'meter'", "'inch'");
    let e = parse_err(&text);
    assert_eq!(e.field.as_deref(), Some("LENGTH"));
    assert_eq!(e.line, Some(line_of(&text, "LENGTH")));
    let e = parse_err(&fsae_original_text().replace("'radians'", "'degrees'"));
    assert_eq!(e.field.as_deref(), Some("ANGLE"));
    // Chrono writes 'radian'.
    assert!(
        TireParams::parse(&fsae_original_text().replace("'radians'", "'radian'"), Path::new("x")).is_ok()
    );
}

#[test]
fn bad_values_and_ranges() {
    let e = parse_err(&set_key(&fsae_original_text(), "FNOMIN", "0"));
    assert_eq!(e.field.as_deref(), Some("FNOMIN"));
    let e = parse_err(&set_key(&fsae_original_text(), "FZMAX", "-5"));
    assert_eq!(e.field.as_deref(), Some("FZMAX"));
    let e = parse_err(&set_key(&fsae_original_text(), "TYRESIDE", "'Middle'"));
    assert_eq!(e.field.as_deref(), Some("TYRESIDE"));
}

/// An MF 5.2 file (FITTYP 6): PTX/PTY relaxation and the PHY3 camber shift.
fn mf52_text() -> String {
    let mut t = set_key(&fsae_original_text(), "FITTYP", "6");
    t = set_key(&t, "PHY1", "0\nPHY3 = 0.1");
    t = set_key(&t, "RHX1", "0\nPTX1 = 2.0\nPTX2 = 0.5\nPTX3 = 0.2");
    t = set_key(&t, "RVY6", "10\nPTY1 = 1.5\nPTY2 = 2.5");
    t
}

#[test]
fn mf52_relaxation_from_ptx_pty() {
    let p = parse(&mf52_text());
    assert_eq!((p.version, p.relax), (MfVersion::Mf52, RelaxModel::Ptx));
    let mf = MagicFormula::new(p, MfOptions::default());
    let (fz, r0, fz0): (f64, f64, f64) = (1300.0, 0.26, 1000.0);
    let dfz = (fz - fz0) / fz0;
    let sk = (2.0 + 0.5 * dfz) * (-0.2 * dfz).exp() * r0 * fz / fz0;
    let sa = 1.5 * (2.0 * (fz / (2.5 * fz0)).atan()).sin() * r0;
    let (a, b) = mf.relaxation_lengths(fz, 0.0, 0.0);
    assert!((a - sk).abs() < 1e-12 && (b - sa).abs() < 1e-12, "{a} {b} vs {sk} {sa}");
    // The same file as MF 6.1 uses the structural stiffnesses instead.
    let p61 = parse(&set_key(&mf52_text(), "FITTYP", "61"));
    assert_eq!(p61.relax, RelaxModel::Structural);
}

#[test]
fn mf52_camber_shift_uses_phy3() {
    let mf = MagicFormula::new(parse(&mf52_text()), MfOptions::default());
    let (fz, gamma): (f64, f64) = (1000.0, 0.03);
    // α = 0, κ = 0, FNOMIN: SHy = PHY3·γ, SVy = 0, Kyα = −36000, Dy = 3000.
    let by: f64 = -36000.0 / (1.3 * 3000.0 + 1e-6);
    let expect = 3000.0 * (1.3 * (by * 0.1 * gamma).atan()).sin();
    let fy = mf.eval(&point(fz, 0.0, 0.0, gamma), false).fy;
    assert!((fy - expect).abs() < 1e-9, "{fy} vs {expect}");
    // MF 6.1 with the same coefficients: camber through PKY6 instead.
    let mf61 = MagicFormula::new(parse(&set_key(&mf52_text(), "FITTYP", "61")), MfOptions::default());
    let kyg = -2.0 * fz;
    let expect61 = 3000.0 * (1.3 * (by * (kyg * gamma / (-36000.0 + -1e-6))).atan()).sin();
    let fy61 = mf61.eval(&point(fz, 0.0, 0.0, gamma), false).fy;
    assert!((fy61 - expect61).abs() < 1e-9, "{fy61} vs {expect61}");
    assert!((fy - fy61).abs() > 1.0);
}

#[test]
fn pac2002_without_fittyp() {
    let mut t = remove_key(&mf52_text(), "FITTYP");
    t = set_key(&t, "PROPERTY_FILE_FORMAT", "'PAC2002'");
    t = remove_key(&t, "INFLPRES");
    t = remove_key(&t, "NOMPRES");
    t = t.replace("[OPERATING_CONDITIONS]", "[TIRE_CONDITIONS]\nIP = 90000\nIP_NOM = 85000");
    let p = parse(&t);
    assert_eq!((p.version, p.fittyp, p.relax), (MfVersion::Mf52, 0, RelaxModel::Ptx));
    assert_eq!((p.inflpres, p.nompres), (90000.0, 85000.0));
    // MF 5.2 contact patch: b = WIDTH/2.
    let mf = MagicFormula::new(p, MfOptions::default());
    assert_eq!(mf.contact_patch(1000.0, 0.0).1, 0.1905 / 2.0);
}

#[test]
fn repeated_keys_name_both_lines() {
    // Within a section: PDY1 again right after itself.
    let text = set_key(&fsae_original_text(), "PDY1", "3\nPDY1 = 9.9");
    let first = line_of(&text, "PDY1");
    let e = parse_err(&text);
    assert_eq!((e.field.as_deref(), e.line), (Some("PDY1"), Some(first + 1)), "{e}");
    let msg = e.to_string();
    assert!(msg.contains("/data/bad.tir") && msg.contains(&format!("line {first}")), "{msg}");
    // A key the equations read, again in another section: it would override too.
    let text = set_key(&fsae_original_text(), "QSY1", "0.01\nLMUY = 0.6");
    let e = parse_err(&text);
    assert_eq!(e.field.as_deref(), Some("LMUY"), "{e}");
    assert!(e.to_string().contains(&format!("line {}", line_of(&text, "LMUY"))), "{e}");
    // Same in any case, and in a section of its own kind ([UNITS] twice).
    let text = set_key(&fsae_original_text(), "PCX1", "1.5\npcx1 = 1.6");
    assert_eq!(parse_err(&text).field.as_deref(), Some("PCX1"));
    let text = fsae_original_text().replacen("[UNITS]", "[UNITS]\nLENGTH = 'meter'", 1);
    assert_eq!(parse_err(&text).field.as_deref(), Some("LENGTH"));
    // An older name of the same value (IP_NOM for NOMPRES).
    let text = set_key(&fsae_original_text(), "NOMPRES", "85000\nIP_NOM = 90000");
    let e = parse_err(&text);
    assert_eq!(e.field.as_deref(), Some("IP_NOM"), "{e}");
    assert!(e.to_string().contains(&format!("as `NOMPRES` on line {}", line_of(&text, "NOMPRES"))), "{e}");
    // [UNITS] MASS and [INERTIA] MASS are different keys (the reference files).
    assert!(parse(&fsae_original_text()).raw.iter().filter(|e| e.key == "MASS").count() == 2);
}

#[test]
fn unclosed_quotes_name_their_line() {
    // A text key the reader does not check, so only the quote can fail it;
    // the `$` comment after the open quote must not end up in the text.
    for (value, what) in [("'tir   $ file type", "unclosed"), ("\"tir", "unclosed"), ("'tir' 'x'", "quoted")]
    {
        let text = set_key(&fsae_original_text(), "FILE_TYPE", value);
        let e = parse_err(&text);
        assert_eq!(
            (e.field.as_deref(), e.line),
            (Some("FILE_TYPE"), Some(line_of(&text, "FILE_TYPE"))),
            "{e}"
        );
        assert!(e.to_string().contains(what), "{value}: {e}");
    }
    // Closed quotes of either kind, empty text and an apostrophe inside double quotes are fine.
    for value in ["'tir'", "\"tir\"", "''", "\"tyre's\""] {
        parse(&set_key(&fsae_original_text(), "FILE_TYPE", value));
    }
}

#[test]
fn unknown_sections_are_a_warning_naming_the_line() {
    // Tools add sections of their own ([GOODYEAR] in Chrono's files): kept, warned.
    let text = fsae_original_text().replacen("[MODEL]", "[GOODYEAR]\nTEST_DEVICE = 'CALSPAN'\n[MODEL]", 1);
    let p = parse(&text);
    assert_eq!(p.warnings.len(), 1, "{:?}", p.warnings);
    let w = &p.warnings[0];
    assert_eq!(w.line, Some(text.lines().position(|l| l == "[GOODYEAR]").unwrap() + 1));
    assert!(w.to_string().starts_with("test.tir:") && w.to_string().contains("[GOODYEAR]"), "{w}");
    assert_eq!(p.raw_value("TEST_DEVICE").unwrap().section, "GOODYEAR");
    // Every reference and vehicle file uses known sections only.
    for file in every_tir_file() {
        let p = TireParams::from_file(&file).unwrap();
        assert!(p.warnings.is_empty(), "{}: {:?}", file.display(), p.warnings);
    }
}

#[test]
fn impossible_values_name_key_and_line() {
    for (key, value, needle) in [
        ("RIM_RADIUS", "0.26", "UNLOADED_RADIUS"), // = the free radius
        ("RIM_RADIUS", "0.3", "UNLOADED_RADIUS"),
        ("RIM_RADIUS", "-0.1", ">= 0"),
        ("LMUY", "-0.6", ">= 0"),
        ("LMUX", "-1", ">= 0"),
        ("LKY", "-1", ">= 0"),
        ("LCX", "-1", ">= 0"),
        ("LMY", "-1", ">= 0"),
        ("INFLPRES", "0", "> 0"),
        ("INFLPRES", "-85000", "> 0"),
        ("NOMPRES", "0", "> 0"),
        ("NOMPRES", "-1", "> 0"),
    ] {
        let text = set_key(&fsae_original_text(), key, value);
        let e = parse_err(&text);
        assert_eq!(
            (e.field.as_deref(), e.line),
            (Some(key), Some(line_of(&text, key))),
            "{key} = {value}: {e}"
        );
        assert!(e.to_string().contains(needle) && e.to_string().contains(value), "{key} = {value}: {e}");
    }
    // What may be negative or zero stays accepted: shifts, curvatures, camber
    // scalings, a zero shape or stiffness scaling, a rim radius just inside.
    for (key, value) in [("LHY", "-1"), ("LEY", "-0.5"), ("LKYC", "-1"), ("LVX", "-1"), ("LCX", "0")] {
        parse(&set_key(&fsae_original_text(), key, value));
    }
    assert_eq!(parse(&set_key(&fsae_original_text(), "RIM_RADIUS", "0.2599")).rim_radius, 0.2599);
    // MF 5.2 has no pressure terms: an IP of 0 there is not used, so not refused.
    let mut t = set_key(&mf52_text(), "INFLPRES", "0");
    t = set_key(&t, "NOMPRES", "0");
    assert_eq!(parse(&t).version, MfVersion::Mf52);
}
