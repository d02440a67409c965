//! `rover lsp` under a real LSP client nobody here wrote: Neovim's built-in
//! one, headless (tests/fixtures/lsp/nvim_session.lua). Prints the session's
//! transcript; `--nocapture` shows it. Without `nvim` the test fails:
//! scripts/setup installs Debian's `neovim`.

mod common;
use common::*;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const MISSION: &str = "mission \"round\" {\n  map \"../maps/plant.yaml\"\n  GOTO \"dok\"\n  wait 10 s\n  Log   \"done\"\n}\n";

#[test]
fn neovim_reads_diagnostics_completes_and_formats() {
    let found = Command::new("nvim")
        .arg("--version")
        .stdout(Stdio::null())
        .status();
    assert!(
        found.is_ok_and(|s| s.success()),
        "nvim is not installed: this test drives rover lsp from Neovim's LSP client; \
         run scripts/setup (as root it runs `apt-get install -y neovim`)"
    );
    let ws = temp_dir("lsp-nvim");
    std::fs::create_dir_all(ws.join("missions")).unwrap();
    std::fs::create_dir_all(ws.join("maps")).unwrap();
    for f in ["plant.yaml", "plant.pgm", "plant.places.yaml"] {
        std::fs::copy(root().join("maps").join(f), ws.join("maps").join(f)).unwrap();
    }
    std::fs::write(ws.join("missions/round.mis"), MISSION).unwrap();
    let transcript = ws.join("transcript.txt");
    let script = root().join("tests/fixtures/lsp/nvim_session.lua");
    let mut child = Command::new("nvim")
        .args(["--headless", "--clean", "-n", "-c"])
        .arg(format!("luafile {}", script.display()))
        .env("ROVER_WS", &ws)
        .env("ROVER_BIN", env!("CARGO_BIN_EXE_rover"))
        .env("ROVER_TRANSCRIPT", &transcript)
        .env("XDG_STATE_HOME", ws.join("state"))
        .env("XDG_CACHE_HOME", ws.join("cache"))
        .current_dir(&ws)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .spawn()
        .expect("nvim starts");
    // A generous bound for a loaded machine; the session itself takes ~1 s.
    let deadline = Instant::now() + Duration::from_secs(120);
    while child.try_wait().unwrap().is_none() {
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("nvim did not finish in 120 s");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let t = std::fs::read_to_string(&transcript).expect("nvim wrote the transcript");
    println!("---- Neovim session transcript ----\n{t}-----------------------------------");
    assert!(!t.contains("ERROR"), "{t}");
    let lines: Vec<&str> = t.lines().collect();
    let find = |p: &str| {
        lines
            .iter()
            .find(|l| l.starts_with(p))
            .copied()
            .unwrap_or_else(|| panic!("no `{p}` in\n{t}"))
    };
    let d = find("diagnostic ");
    assert!(
        d.starts_with("diagnostic 3:8 severity=1 unknown place `dok`"),
        "{d}"
    );
    assert!(d.contains("did you mean `dock`?"), "{d}");
    let places = find("completion inside").split_once(": ").unwrap().1;
    let places: Vec<&str> = places.split(' ').collect();
    assert_eq!(places[0], "dock", "places first, in order: {places:?}");
    assert!(
        places.contains(&"pump-1") && places.contains(&"hall"),
        "{places:?}"
    );
    assert!(
        !places.contains(&"goto"),
        "no keywords inside quotes: {places:?}"
    );
    let units = find("completion after").split_once(": ").unwrap().1;
    let units: Vec<&str> = units.split(' ').collect();
    assert!(
        units.contains(&"m") && units.contains(&"s") && units.contains(&"km/h"),
        "{units:?}"
    );
    assert!(!units.contains(&"dock"), "{units:?}");
    assert!(t.contains("diagnostics: 0"), "the fix clears them:\n{t}");
    // Formatting gives what `rover fmt` writes for the fixed text.
    let formatted: String = t
        .split("== formatting\n")
        .nth(1)
        .unwrap()
        .lines()
        .map(|l| {
            format!(
                "{}\n",
                l.strip_prefix("| ").unwrap_or(l.trim_start_matches('|'))
            )
        })
        .collect();
    let fixed = ws.join("missions/fixed.mis");
    std::fs::write(&fixed, MISSION.replace("dok", "dock")).unwrap();
    assert_eq!(rover_in(&ws, &["fmt", "missions/fixed.mis"]).code, 0);
    assert_eq!(formatted, std::fs::read_to_string(&fixed).unwrap());
    assert!(
        formatted.contains("  goto \"dock\"\n  wait 10 s\n  log \"done\"\n"),
        "{formatted}"
    );
}
