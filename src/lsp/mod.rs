//! `rover lsp`: a language server for missions, over stdio, on `lsp-server`
//! (framing, channels) and `lsp-types` (messages). One thread answers in
//! order; diagnostics wait [`DEBOUNCE`] after the last change so that a
//! burst of keystrokes is checked once. Every handler runs under
//! `catch_unwind`: a broken map or a half-typed line gives a diagnostic or
//! an error response, never a dead server.
//!
//! `analysis` holds the answers, `position` the LSP/byte position maths.

pub mod analysis;
pub mod position;

use crate::exit::Outcome;
use crossbeam_channel::{Receiver, RecvTimeoutError, Sender};
use lsp_server::{Connection, ErrorCode, Message, Notification, Request, Response};
use lsp_types as lsp;
use lsp_types::notification::Notification as _;
use std::collections::HashMap;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::str::FromStr as _;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Diagnostics wait this long after the last change: about the gap between
/// a fast typist's keystrokes, so a check runs when typing pauses.
pub const DEBOUNCE: Duration = Duration::from_millis(150);

/// What the reader thread sends when a message cannot be read (bad header,
/// not JSON, not JSON-RPC): the main loop logs it and goes on.
const MALFORMED: &str = "rover/malformedMessage";

pub fn run_stdio() -> Outcome {
    let (conn, reader, writer) = stdio_connection();
    let clean = serve(&conn);
    drop(conn);
    // The writer ends once the connection's sender is gone: all is written.
    let _ = writer.join();
    drop(reader); // it may still wait on stdin; the process ends it
    if clean { Outcome::Ok } else { Outcome::Invalid }
}

/// stdin/stdout as a [`Connection`]. Unlike `Connection::stdio`, a message
/// that cannot be read is reported and skipped instead of ending the reader.
fn stdio_connection() -> (Connection, JoinHandle<()>, JoinHandle<()>) {
    let (to_main, receiver) = crossbeam_channel::unbounded::<Message>();
    let (sender, to_stdout): (Sender<Message>, Receiver<Message>) = crossbeam_channel::unbounded();
    let writer = std::thread::spawn(move || {
        let mut out = std::io::stdout().lock();
        for m in to_stdout {
            if m.write(&mut out).is_err() {
                break;
            }
        }
    });
    let reader = std::thread::spawn(move || {
        let mut input = std::io::stdin().lock();
        loop {
            let msg = match Message::read(&mut input) {
                Ok(Some(m)) => m,
                Ok(None) => break,
                Err(e) if e.kind() == std::io::ErrorKind::InvalidData => {
                    Message::Notification(Notification::new(MALFORMED.into(), e.to_string()))
                }
                Err(_) => break,
            };
            let exit = matches!(&msg, Message::Notification(n) if n.method == "exit");
            if to_main.send(msg).is_err() || exit {
                break;
            }
        }
    });
    (Connection { sender, receiver }, reader, writer)
}

struct Server<'c> {
    conn: &'c Connection,
    docs: HashMap<lsp::Uri, String>,
    /// Workspace folders from `initialize`; empty means any file is in.
    roots: Vec<PathBuf>,
    /// Documents whose diagnostics are due, and when.
    due: HashMap<lsp::Uri, Instant>,
    initialized: bool,
    shutdown: bool,
}

/// Serve one client until `exit` or the connection closes. True when the
/// client asked for `shutdown` before `exit`.
pub fn serve(conn: &Connection) -> bool {
    let mut s = Server {
        conn,
        docs: HashMap::new(),
        roots: Vec::new(),
        due: HashMap::new(),
        initialized: false,
        shutdown: false,
    };
    loop {
        let wait = s
            .due
            .values()
            .min()
            .map(|t| t.saturating_duration_since(Instant::now()));
        let msg = match wait {
            Some(w) => match conn.receiver.recv_timeout(w) {
                Ok(m) => Some(m),
                Err(RecvTimeoutError::Timeout) => None,
                Err(RecvTimeoutError::Disconnected) => return false,
            },
            None => match conn.receiver.recv() {
                Ok(m) => Some(m),
                Err(_) => return false,
            },
        };
        match msg {
            Some(Message::Notification(n)) if n.method == "exit" => return s.shutdown,
            Some(Message::Request(r)) => s.request(r),
            Some(Message::Notification(n)) => s.notification(n),
            Some(Message::Response(_)) | None => {}
        }
        s.publish_due();
    }
}

impl Server<'_> {
    fn send(&self, m: impl Into<Message>) {
        let _ = self.conn.sender.send(m.into());
    }

    fn log(&self, typ: lsp::MessageType, message: String) {
        let params = lsp::LogMessageParams { typ, message };
        self.send(Notification::new(
            lsp::notification::LogMessage::METHOD.into(),
            params,
        ));
    }

    fn request(&mut self, r: Request) {
        let id = r.id.clone();
        if r.method == "initialize" {
            self.initialize(r);
            return;
        }
        if !self.initialized {
            let e = Response::new_err(
                id,
                ErrorCode::ServerNotInitialized as i32,
                "send initialize first".into(),
            );
            return self.send(e);
        }
        if r.method == "shutdown" {
            self.shutdown = true;
            return self.send(Response::new_ok(id, ()));
        }
        let method = r.method.clone();
        let answer = catch_unwind(AssertUnwindSafe(|| self.answer(r)));
        let response = match answer {
            Ok(Ok(value)) => Response::new_ok(id, value),
            Ok(Err((code, message))) => Response::new_err(id, code as i32, message),
            Err(panic) => {
                let what = panic_text(&panic);
                self.log(lsp::MessageType::ERROR, format!("{method} failed: {what}"));
                Response::new_err(
                    id,
                    ErrorCode::InternalError as i32,
                    format!("rover failed on {method}: {what}"),
                )
            }
        };
        self.send(response);
    }

    fn initialize(&mut self, r: Request) {
        let params: lsp::InitializeParams = match serde_json::from_value(r.params) {
            Ok(p) => p,
            Err(e) => {
                let e = Response::new_err(
                    r.id,
                    ErrorCode::InvalidParams as i32,
                    format!("bad initialize params: {e}"),
                );
                return self.send(e);
            }
        };
        #[allow(deprecated)] // root_uri: older clients send only this.
        let uris: Vec<lsp::Uri> = match (params.workspace_folders, params.root_uri) {
            (Some(f), _) if !f.is_empty() => f.into_iter().map(|f| f.uri).collect(),
            (_, Some(root)) => vec![root],
            _ => Vec::new(),
        };
        self.roots = uris
            .iter()
            .filter_map(file_path)
            .map(|p| p.canonicalize().unwrap_or(p))
            .collect();
        let caps = lsp::ServerCapabilities {
            text_document_sync: Some(lsp::TextDocumentSyncCapability::Kind(
                lsp::TextDocumentSyncKind::FULL,
            )),
            completion_provider: Some(lsp::CompletionOptions {
                trigger_characters: Some(vec!["\"".into(), " ".into()]),
                ..Default::default()
            }),
            hover_provider: Some(lsp::HoverProviderCapability::Simple(true)),
            definition_provider: Some(lsp::OneOf::Left(true)),
            document_formatting_provider: Some(lsp::OneOf::Left(true)),
            ..Default::default()
        };
        let result = lsp::InitializeResult {
            capabilities: caps,
            server_info: Some(lsp::ServerInfo {
                name: "rover".into(),
                version: Some(env!("CARGO_PKG_VERSION").into()),
            }),
        };
        self.initialized = true;
        self.send(Response::new_ok(r.id, result));
    }

    /// The answer to a request other than initialize and shutdown.
    fn answer(&mut self, r: Request) -> Result<serde_json::Value, (ErrorCode, String)> {
        use lsp_types::request::{
            Completion, Formatting, GotoDefinition, HoverRequest, Request as _,
        };
        fn params<P: serde::de::DeserializeOwned>(r: &Request) -> Result<P, (ErrorCode, String)> {
            serde_json::from_value(r.params.clone()).map_err(|e| {
                (
                    ErrorCode::InvalidParams,
                    format!("bad params for {}: {e}", r.method),
                )
            })
        }
        let json = |v: Result<serde_json::Value, serde_json::Error>| {
            v.map_err(|e| (ErrorCode::InternalError, e.to_string()))
        };
        match r.method.as_str() {
            Completion::METHOD => {
                let p: lsp::CompletionParams = params(&r)?;
                let (path, text) = self.document(&p.text_document_position.text_document.uri)?;
                let items = analysis::completion(&path, text, p.text_document_position.position);
                json(serde_json::to_value(lsp::CompletionResponse::Array(items)))
            }
            HoverRequest::METHOD => {
                let p: lsp::HoverParams = params(&r)?;
                let (path, text) =
                    self.document(&p.text_document_position_params.text_document.uri)?;
                json(serde_json::to_value(analysis::hover(
                    &path,
                    text,
                    p.text_document_position_params.position,
                )))
            }
            GotoDefinition::METHOD => {
                let p: lsp::GotoDefinitionParams = params(&r)?;
                let (path, text) =
                    self.document(&p.text_document_position_params.text_document.uri)?;
                let found =
                    analysis::definition(&path, text, p.text_document_position_params.position);
                let loc = found
                    .and_then(|(file, range)| Some(lsp::Location::new(file_uri(&file)?, range)));
                json(serde_json::to_value(
                    loc.map(lsp::GotoDefinitionResponse::Scalar),
                ))
            }
            Formatting::METHOD => {
                let p: lsp::DocumentFormattingParams = params(&r)?;
                let (path, text) = self.document(&p.text_document.uri)?;
                let edits =
                    analysis::formatting(&path, text).map_err(|m| (ErrorCode::RequestFailed, m))?;
                json(serde_json::to_value(edits))
            }
            other => Err((
                ErrorCode::MethodNotFound,
                format!("rover lsp does not handle `{other}`"),
            )),
        }
    }

    /// An open document's path and text, or why there is none.
    fn document(&self, uri: &lsp::Uri) -> Result<(PathBuf, &str), (ErrorCode, String)> {
        let text = self.docs.get(uri).ok_or((
            ErrorCode::InvalidParams,
            format!("{} is not open", uri.as_str()),
        ))?;
        let path = self
            .checkable(uri)
            .map_err(|m| (ErrorCode::InvalidParams, m))?;
        Ok((path, text))
    }

    /// A document's path, if it is a file inside the workspace.
    fn checkable(&self, uri: &lsp::Uri) -> Result<PathBuf, String> {
        let path = file_path(uri).ok_or_else(|| {
            format!(
                "{} is not a file; save the mission to check it against its map bundle",
                uri.as_str()
            )
        })?;
        let real = path
            .parent()
            .and_then(|d| d.canonicalize().ok())
            .map(|d| d.join(path.file_name().unwrap_or_default()));
        let real = real.unwrap_or_else(|| path.clone());
        if self.roots.is_empty() || self.roots.iter().any(|r| real.starts_with(r)) {
            Ok(path)
        } else {
            let roots: Vec<String> = self.roots.iter().map(|r| r.display().to_string()).collect();
            Err(format!(
                "{} is outside the workspace ({}); rover checks missions only inside it: open the folder that holds it",
                path.display(),
                roots.join(", ")
            ))
        }
    }

    fn notification(&mut self, n: Notification) {
        let method = n.method.clone();
        let result = catch_unwind(AssertUnwindSafe(|| self.handle_notification(n)));
        match result {
            Ok(Ok(())) => {}
            Ok(Err(message)) => self.log(lsp::MessageType::WARNING, message),
            Err(panic) => self.log(
                lsp::MessageType::ERROR,
                format!("{method} failed: {}", panic_text(&panic)),
            ),
        }
    }

    fn handle_notification(&mut self, n: Notification) -> Result<(), String> {
        use lsp_types::notification::{
            DidChangeTextDocument, DidCloseTextDocument, DidOpenTextDocument, DidSaveTextDocument,
            Initialized, ShowMessage,
        };
        let bad = |e: serde_json::Error| format!("bad params for {}: {e}", n.method);
        match n.method.as_str() {
            DidOpenTextDocument::METHOD => {
                let p: lsp::DidOpenTextDocumentParams =
                    serde_json::from_value(n.params.clone()).map_err(bad)?;
                self.docs
                    .insert(p.text_document.uri.clone(), p.text_document.text);
                // Opening shows diagnostics at once; typing waits for a pause.
                self.due.insert(p.text_document.uri, Instant::now());
            }
            DidChangeTextDocument::METHOD => {
                let p: lsp::DidChangeTextDocumentParams =
                    serde_json::from_value(n.params.clone()).map_err(bad)?;
                // Full sync: the last change holds the whole text.
                if let Some(c) = p.content_changes.into_iter().next_back() {
                    self.docs.insert(p.text_document.uri.clone(), c.text);
                    self.due
                        .insert(p.text_document.uri, Instant::now() + DEBOUNCE);
                }
            }
            DidSaveTextDocument::METHOD => {
                let p: lsp::DidSaveTextDocumentParams =
                    serde_json::from_value(n.params.clone()).map_err(bad)?;
                // The map bundle may have changed beside it: check again.
                self.due.insert(p.text_document.uri, Instant::now());
            }
            DidCloseTextDocument::METHOD => {
                let p: lsp::DidCloseTextDocumentParams =
                    serde_json::from_value(n.params.clone()).map_err(bad)?;
                self.docs.remove(&p.text_document.uri);
                self.due.remove(&p.text_document.uri);
                self.publish(p.text_document.uri, Vec::new());
            }
            MALFORMED => {
                let what = n
                    .params
                    .as_str()
                    .unwrap_or("unreadable message")
                    .to_string();
                let message = format!("rover lsp skipped a message it could not read: {what}");
                self.log(lsp::MessageType::ERROR, message.clone());
                let params = lsp::ShowMessageParams {
                    typ: lsp::MessageType::ERROR,
                    message,
                };
                self.send(Notification::new(ShowMessage::METHOD.into(), params));
            }
            Initialized::METHOD => {}
            m if m.starts_with("$/") => {}
            m => return Err(format!("rover lsp ignores the notification `{m}`")),
        }
        Ok(())
    }

    fn publish_due(&mut self) {
        let now = Instant::now();
        let ready: Vec<lsp::Uri> = self
            .due
            .iter()
            .filter(|(_, t)| **t <= now)
            .map(|(u, _)| u.clone())
            .collect();
        for uri in ready {
            self.due.remove(&uri);
            let Some(text) = self.docs.get(&uri) else {
                continue;
            };
            let diags = match self.checkable(&uri) {
                Ok(path) => {
                    let r = catch_unwind(AssertUnwindSafe(|| analysis::diagnostics(&path, text)));
                    r.unwrap_or_else(|panic| {
                        vec![whole_document_error(format!(
                            "rover failed while checking this mission: {}",
                            panic_text(&panic)
                        ))]
                    })
                }
                Err(message) => {
                    self.log(lsp::MessageType::WARNING, message.clone());
                    vec![whole_document_error(message)]
                }
            };
            self.publish(uri, diags);
        }
    }

    fn publish(&self, uri: lsp::Uri, diagnostics: Vec<lsp::Diagnostic>) {
        let params = lsp::PublishDiagnosticsParams {
            uri,
            diagnostics,
            version: None,
        };
        self.send(Notification::new(
            lsp::notification::PublishDiagnostics::METHOD.into(),
            params,
        ));
    }
}

/// An error that belongs to no line of the document: shown at its start.
fn whole_document_error(message: String) -> lsp::Diagnostic {
    lsp::Diagnostic {
        severity: Some(lsp::DiagnosticSeverity::ERROR),
        source: Some("rover".into()),
        message,
        ..Default::default()
    }
}

fn panic_text(panic: &Box<dyn std::any::Any + Send>) -> String {
    panic
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| panic.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic".into())
}

/// The path of a `file:` URI, percent-decoded.
pub fn file_path(uri: &lsp::Uri) -> Option<PathBuf> {
    let rest = uri.as_str().strip_prefix("file://")?;
    // `file://host/path`: only the local host.
    let rest = rest.strip_prefix("localhost").unwrap_or(rest);
    if !rest.starts_with('/') {
        return None;
    }
    let bytes = rest.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' && i + 2 < bytes.len() {
            if let Ok(b) = u8::from_str_radix(std::str::from_utf8(&bytes[i + 1..i + 3]).ok()?, 16) {
                out.push(b);
                i += 3;
                continue;
            }
        }
        out.push(bytes[i]);
        i += 1;
    }
    Some(PathBuf::from(String::from_utf8(out).ok()?))
}

/// A `file:` URI for a path, percent-encoding what a URI path may not hold.
pub fn file_uri(path: &Path) -> Option<lsp::Uri> {
    let abs = std::path::absolute(path).ok()?;
    let mut s = String::from("file://");
    for b in abs.to_str()?.bytes() {
        if b.is_ascii_alphanumeric() || b"/-._~".contains(&b) {
            s.push(b as char);
        } else {
            s.push_str(&format!("%{b:02X}"));
        }
    }
    lsp::Uri::from_str(&s).ok()
}
