//! `rover lsp` driven through lsp-server's in-memory connection (the server
//! loop itself) and, for what only a byte stream can carry (malformed
//! messages), through the real binary's stdio.

mod common;
use common::*;
use lsp_server::{Connection, Message, Notification, Request, RequestId, Response};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// A workspace with the plant bundle and `missions/`.
fn workspace(name: &str) -> PathBuf {
    let dir = temp_dir(name);
    std::fs::create_dir_all(dir.join("missions")).unwrap();
    std::fs::create_dir_all(dir.join("maps")).unwrap();
    for f in ["plant.yaml", "plant.pgm", "plant.places.yaml"] {
        std::fs::copy(root().join("maps").join(f), dir.join("maps").join(f)).unwrap();
    }
    dir.canonicalize().unwrap()
}

fn uri(p: &Path) -> String {
    rover::lsp::file_uri(p).unwrap().as_str().to_string()
}

struct Client {
    conn: Connection,
    next_id: i32,
    /// Notifications seen while waiting for responses.
    notes: Vec<Notification>,
}

impl Client {
    fn start(root: &Path) -> (Client, std::thread::JoinHandle<bool>) {
        let (server, conn) = Connection::memory();
        let handle = std::thread::spawn(move || rover::lsp::serve(&server));
        let mut c = Client {
            conn,
            next_id: 0,
            notes: Vec::new(),
        };
        let r = c.request(
            "initialize",
            json!({ "capabilities": {}, "rootUri": uri(root) }),
        );
        assert!(r.response_result.is_ok(), "{r:?}");
        assert_eq!(
            r.response_result.as_ref().unwrap()["capabilities"]["documentFormattingProvider"],
            true
        );
        c.notify("initialized", json!({}));
        (c, handle)
    }

    fn request(&mut self, method: &str, params: Value) -> Response {
        self.next_id += 1;
        let id = RequestId::from(self.next_id);
        self.conn
            .sender
            .send(Request::new(id.clone(), method.into(), params).into())
            .unwrap();
        loop {
            match self
                .conn
                .receiver
                .recv_timeout(Duration::from_secs(30))
                .expect("an answer")
            {
                Message::Response(r) if r.id == id => return r,
                Message::Notification(n) => self.notes.push(n),
                _ => {}
            }
        }
    }

    fn notify(&self, method: &str, params: Value) {
        self.conn
            .sender
            .send(Notification::new(method.into(), params).into())
            .unwrap();
    }

    /// The next diagnostics published for `uri`.
    fn diagnostics(&mut self, uri: &str) -> Vec<Value> {
        if let Some(i) = self.notes.iter().position(|n| is_publish(n, uri)) {
            let n = self.notes.remove(i);
            return n.params["diagnostics"].as_array().unwrap().clone();
        }
        loop {
            match self
                .conn
                .receiver
                .recv_timeout(Duration::from_secs(30))
                .expect("diagnostics")
            {
                Message::Notification(n) if is_publish(&n, uri) => {
                    return n.params["diagnostics"].as_array().unwrap().clone();
                }
                Message::Notification(n) => self.notes.push(n),
                _ => {}
            }
        }
    }

    fn open(&self, uri: &str, text: &str) {
        let doc = json!({ "uri": uri, "languageId": "rover", "version": 1, "text": text });
        self.notify("textDocument/didOpen", json!({ "textDocument": doc }));
    }

    fn at(&mut self, method: &str, uri: &str, line: u32, character: u32) -> Response {
        let pos = json!({ "textDocument": { "uri": uri }, "position": { "line": line, "character": character } });
        self.request(method, pos)
    }
}

fn is_publish(n: &Notification, uri: &str) -> bool {
    n.method == "textDocument/publishDiagnostics" && n.params["uri"] == uri
}

fn labels(r: &Response) -> Vec<String> {
    let items = r
        .response_result
        .as_ref()
        .unwrap()
        .as_array()
        .cloned()
        .unwrap_or_default();
    let mut items: Vec<(String, String)> = items
        .iter()
        .map(|i| {
            (
                i["sortText"].as_str().unwrap_or("").to_string(),
                i["label"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    items.sort();
    items.into_iter().map(|(_, l)| l).collect()
}

const TYPO: &str =
    "mission \"typo\" {\n  map \"../maps/plant.yaml\"\n  goto \"dok\"\n  wait 10 s\n}\n";

#[test]
fn diagnostics_completion_hover_definition_formatting() {
    let ws = workspace("lsp-memory");
    let (mut c, server) = Client::start(&ws);
    let mission = ws.join("missions/typo.mis");
    let u = uri(&mission);
    c.open(&u, TYPO);
    let d = c.diagnostics(&u);
    assert_eq!(d.len(), 1, "{d:?}");
    assert_eq!(d[0]["range"]["start"], json!({ "line": 2, "character": 7 }));
    assert_eq!(d[0]["severity"], 1);
    let msg = d[0]["message"].as_str().unwrap();
    assert!(
        msg.contains("unknown place `dok`") && msg.contains("did you mean `dock`?"),
        "{msg}"
    );
    // The same as `rover check` on the same text.
    std::fs::write(&mission, TYPO).unwrap();
    let check = rover_in(&ws, &["check", "--json", "missions/typo.mis"]);
    let v: Value = serde_json::from_str(&check.stdout).unwrap();
    assert_eq!(v["diagnostics"][0]["line"], 3);
    assert_eq!(v["diagnostics"][0]["column"], 8);
    assert!(
        msg.starts_with(v["diagnostics"][0]["message"].as_str().unwrap()),
        "{msg}"
    );

    // Names inside the quotes: places first.
    let names = labels(&c.at("textDocument/completion", &u, 2, 8));
    assert!(
        names.contains(&"dock".to_string()) && names.contains(&"pump-1".to_string()),
        "{names:?}"
    );
    assert!(
        !names.contains(&"goto".to_string()),
        "no keywords inside quotes: {names:?}"
    );
    assert!(
        names.iter().position(|n| n == "dock") < names.iter().position(|n| n == "hall"),
        "{names:?}"
    );
    // Units after a number.
    let units = labels(&c.at("textDocument/completion", &u, 3, 10));
    assert!(
        units.contains(&"s".to_string()) && units.contains(&"min".to_string()),
        "{units:?}"
    );
    assert!(!units.contains(&"dock".to_string()), "{units:?}");
    // Keywords on an empty line.
    let kw = labels(&c.at("textDocument/completion", &u, 4, 0));
    assert!(
        kw.contains(&"for each sensor".to_string()) && kw.contains(&"sweep".to_string()),
        "{kw:?}"
    );

    // Hover: a place's coordinates; a step's estimate on a valid mission.
    let fixed = TYPO.replace("dok", "dock");
    c.notify(
        "textDocument/didChange",
        json!({
            "textDocument": { "uri": u, "version": 2 },
            "contentChanges": [{ "text": fixed }],
        }),
    );
    assert!(c.diagnostics(&u).is_empty(), "fixed");
    let h = c.at("textDocument/hover", &u, 2, 9);
    let text = h.response_result.as_ref().unwrap()["contents"]["value"]
        .as_str()
        .unwrap()
        .to_string();
    assert!(
        text.contains("x 0.60 m") && text.contains("y 0.80 m"),
        "{text}"
    );
    let h = c.at("textDocument/hover", &u, 3, 3);
    let text = h.response_result.as_ref().unwrap()["contents"]["value"]
        .as_str()
        .unwrap()
        .to_string();
    assert!(text.contains("wait") && text.contains("10"), "{text}");

    // Definition: the place's line in the places file.
    let def = c.at("textDocument/definition", &u, 2, 9);
    let loc = def.response_result.clone().unwrap();
    assert_eq!(loc["uri"], uri(&ws.join("maps/plant.places.yaml")));
    let places = std::fs::read_to_string(ws.join("maps/plant.places.yaml")).unwrap();
    let line = loc["range"]["start"]["line"].as_u64().unwrap() as usize;
    assert!(
        places
            .lines()
            .nth(line)
            .unwrap()
            .trim_start()
            .starts_with("dock:"),
        "line {line}"
    );

    // Formatting: rover fmt's text, as one edit.
    let messy = "MISSION \"typo\"{map \"../maps/plant.yaml\"\nGOTO dock\n  wait 10 seconds }\n";
    c.notify(
        "textDocument/didChange",
        json!({
            "textDocument": { "uri": u, "version": 3 },
            "contentChanges": [{ "text": messy }],
        }),
    );
    let f = c.request(
        "textDocument/formatting",
        json!({
            "textDocument": { "uri": u }, "options": { "tabSize": 2, "insertSpaces": true },
        }),
    );
    let edits = f.response_result.clone().unwrap();
    std::fs::write(&mission, messy).unwrap();
    assert_eq!(rover_in(&ws, &["fmt", "missions/typo.mis"]).code, 0);
    assert_eq!(
        edits[0]["newText"],
        std::fs::read_to_string(&mission).unwrap()
    );
    assert!(
        edits[0]["newText"]
            .as_str()
            .unwrap()
            .contains("  goto \"dock\"\n")
    );

    // A text that does not parse: formatting fails with a reason, diagnostics still come.
    c.notify(
        "textDocument/didChange",
        json!({
            "textDocument": { "uri": u, "version": 4 },
            "contentChanges": [{ "text": "mission \"x\" {\n  goto \"do" }],
        }),
    );
    let f = c.request(
        "textDocument/formatting",
        json!({
            "textDocument": { "uri": u }, "options": { "tabSize": 2, "insertSpaces": true },
        }),
    );
    assert!(
        f.response_result
            .clone()
            .unwrap_err()
            .message
            .contains("does not parse")
    );
    // (The clean text's diagnostics may come first: `rover fmt` above took a while.)
    while c.diagnostics(&u).is_empty() {}

    // An unknown method: an error response, and the server goes on.
    let r = c.request("rover/frobnicate", json!({}));
    assert_eq!(
        r.response_result.clone().unwrap_err().code,
        lsp_server::ErrorCode::MethodNotFound as i32
    );
    let r = c.request("textDocument/hover", json!({ "nonsense": true }));
    assert_eq!(
        r.response_result.clone().unwrap_err().code,
        lsp_server::ErrorCode::InvalidParams as i32
    );

    assert!(c.request("shutdown", Value::Null).response_result.is_ok());
    c.notify("exit", Value::Null);
    assert!(server.join().unwrap(), "clean exit after shutdown");
}

#[test]
fn typing_is_debounced_and_broken_maps_do_not_crash() {
    let ws = workspace("lsp-debounce");
    let (mut c, _server) = Client::start(&ws);
    let u = uri(&ws.join("missions/t.mis"));
    c.open(&u, "mission \"t\" {\n  map \"../maps/plant.yaml\"\n}\n");
    assert!(c.diagnostics(&u).is_empty());
    // Five keystrokes in a burst: checked after the pause, on the last text.
    let typed = ["g", "go", "got", "goto", "goto \"nowhere\""];
    for (i, t) in typed.iter().enumerate() {
        let text = format!("mission \"t\" {{\n  map \"../maps/plant.yaml\"\n  {t}\n}}\n");
        c.notify("textDocument/didChange", json!({
            "textDocument": { "uri": u, "version": i + 2 }, "contentChanges": [{ "text": text }],
        }));
    }
    // Checked after the pause, on the last text; a stall of the test
    // thread past the debounce may let one earlier text through, not all.
    let mut publishes = 0;
    loop {
        let d = c.diagnostics(&u);
        publishes += 1;
        if d.iter()
            .any(|d| d["message"].as_str().unwrap().contains("nowhere"))
        {
            break;
        }
    }
    assert!(
        publishes <= 2,
        "{publishes} publishes for a burst of {}",
        typed.len()
    );

    // A broken map bundle: a diagnostic on the map line, naming the file.
    std::fs::write(ws.join("maps/broken.yaml"), "image: [unclosed\n").unwrap();
    let u2 = uri(&ws.join("missions/b.mis"));
    c.open(
        &u2,
        "mission \"b\" {\n  map \"../maps/broken.yaml\"\n  goto \"dock\"\n}\n",
    );
    let d = c.diagnostics(&u2);
    assert_eq!(d[0]["range"]["start"]["line"], 1, "{d:?}");
    assert!(
        d[0]["message"].as_str().unwrap().contains("broken.yaml"),
        "{d:?}"
    );
    // Half-typed lines at every length of a real mission never kill the server.
    let text = std::fs::read_to_string(root().join("missions/plant.mis")).unwrap();
    for cut in (0..text.len())
        .step_by(7)
        .filter(|c| text.is_char_boundary(*c))
    {
        let hover = c.at("textDocument/hover", &u2, 0, 0);
        assert!(hover.response_result.is_ok());
        c.notify(
            "textDocument/didOpen",
            json!({ "textDocument": {
            "uri": u2, "languageId": "rover", "version": 1, "text": &text[..cut] } }),
        );
        let r = c.at(
            "textDocument/completion",
            &u2,
            (text[..cut].lines().count().max(1) - 1) as u32,
            200,
        );
        assert!(r.response_result.is_ok(), "cut {cut}: {r:?}");
    }
}

#[test]
fn a_places_file_changed_on_disk_is_read_again() {
    let ws = workspace("lsp-places-edit");
    let (mut c, _server) = Client::start(&ws);
    let u = uri(&ws.join("missions/p.mis"));
    let text = "mission \"p\" {\n  map \"../maps/plant.yaml\"\n  goto \"bench-1\"\n}\n";
    c.open(&u, text);
    let d = c.diagnostics(&u);
    assert!(
        d[0]["message"]
            .as_str()
            .unwrap()
            .contains("unknown place `bench-1`"),
        "{d:?}"
    );
    let places = ws.join("maps/plant.places.yaml");
    let yaml = std::fs::read_to_string(&places).unwrap();
    let added = yaml.replacen(
        "places:\n",
        "places:\n  bench-1: { x_m: 5.0, y_m: 2.0, heading_deg: 0 }\n",
        1,
    );
    std::fs::write(&places, added).unwrap();
    c.notify(
        "textDocument/didSave",
        json!({ "textDocument": { "uri": u } }),
    );
    assert!(c.diagnostics(&u).is_empty(), "the new place is known");
}

#[test]
fn documents_outside_the_workspace_are_refused_with_a_reason() {
    let ws = workspace("lsp-root");
    let other = workspace("lsp-elsewhere");
    let (mut c, _server) = Client::start(&ws);
    let u = uri(&other.join("missions/x.mis"));
    c.open(&u, TYPO);
    let d = c.diagnostics(&u);
    assert_eq!(d.len(), 1);
    assert!(
        d[0]["message"]
            .as_str()
            .unwrap()
            .contains("outside the workspace"),
        "{d:?}"
    );
    let log = c.notes.iter().any(|n| {
        n.method == "window/logMessage"
            && n.params["message"]
                .as_str()
                .unwrap()
                .contains("outside the workspace")
    });
    assert!(log, "a log message too: {:?}", c.notes);
    let untitled = "untitled:Untitled-1";
    c.open(untitled, TYPO);
    let d = c.diagnostics(untitled);
    assert!(
        d[0]["message"].as_str().unwrap().contains("not a file"),
        "{d:?}"
    );
}

/// Frame and write one raw payload, as a broken client might.
fn send_raw(stdin: &mut impl std::io::Write, payload: &str) {
    write!(stdin, "Content-Length: {}\r\n\r\n{payload}", payload.len()).unwrap();
    stdin.flush().unwrap();
}

#[test]
fn malformed_json_rpc_over_stdio_is_logged_and_skipped() {
    use std::process::{Command, Stdio};
    let ws = workspace("lsp-stdio");
    let mut child = Command::new(env!("CARGO_BIN_EXE_rover"))
        .arg("lsp")
        .current_dir(&ws)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let mut stdout = std::io::BufReader::new(child.stdout.take().unwrap());
    send_raw(&mut stdin, "{this is not json");
    send_raw(
        &mut stdin,
        r#"{"jsonrpc":"2.0","id":1,"method":"initialize","params":{"capabilities":{},"rootUri":null}}"#,
    );
    send_raw(
        &mut stdin,
        r#"{"jsonrpc":"2.0","id":2,"method":"rover/nothing","params":{}}"#,
    );
    send_raw(
        &mut stdin,
        r#"{"jsonrpc":"2.0","id":3,"method":"shutdown"}"#,
    );
    send_raw(&mut stdin, r#"{"jsonrpc":"2.0","method":"exit"}"#);
    let mut seen = Vec::new();
    while let Ok(Some(m)) = Message::read(&mut stdout) {
        seen.push(m);
    }
    let status = child.wait().unwrap();
    assert!(
        status.success(),
        "exit 0 after shutdown and exit: {status:?}"
    );
    let logged = seen.iter().any(|m| matches!(m, Message::Notification(n)
        if n.method == "window/logMessage" && n.params["message"].as_str().unwrap().contains("could not read")));
    assert!(logged, "{seen:?}");
    let answered = |id: i32| {
        seen.iter().find_map(|m| match m {
            Message::Response(r) if r.id == RequestId::from(id) => Some(r.clone()),
            _ => None,
        })
    };
    assert!(
        answered(1).unwrap().response_result.is_ok(),
        "initialized after the bad message"
    );
    assert_eq!(
        answered(2)
            .unwrap()
            .response_result
            .clone()
            .unwrap_err()
            .code,
        lsp_server::ErrorCode::MethodNotFound as i32
    );
    assert!(answered(3).is_some());
}

/// The TextMate grammar highlights every keyword of the pest grammar.
#[test]
fn textmate_grammar_knows_every_keyword() {
    let pest = std::fs::read_to_string(root().join("grammar/mission.pest")).unwrap();
    let tm: Value = serde_json::from_str(
        &std::fs::read_to_string(root().join("editors/rover.tmLanguage.json")).unwrap(),
    )
    .expect("the grammar is JSON");
    let patterns = tm["repository"]["keyword"]["patterns"].as_array().unwrap();
    let words: Vec<String> = patterns
        .iter()
        .flat_map(|p| {
            let m = p["match"].as_str().unwrap();
            let inner = m.split("\\b(").nth(1).unwrap().split(')').next().unwrap();
            inner.split('|').map(str::to_string).collect::<Vec<_>>()
        })
        .collect();
    let kw_block = pest
        .split("keyword = _{")
        .nth(1)
        .unwrap()
        .split('}')
        .next()
        .unwrap();
    let keywords: Vec<&str> = kw_block.split('"').skip(1).step_by(2).collect();
    assert!(keywords.len() > 40, "{keywords:?}");
    for k in keywords {
        assert!(words.iter().any(|w| w == k), "`{k}` is not highlighted");
    }
}
