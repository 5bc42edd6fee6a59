//! Who may change what: bearer tokens for uploads, deletions and exercise answers.
//!
//! Anyone may read and compute. Uploading is open unless an upload token is configured.
//! Deleting robots and asking for exercise answers need a grader or an admin token, and are
//! refused (403) on a server that has neither. An admin or grader token also uploads.
//!
//! Tokens come from files (`--upload-token-file`, …) or the environment
//! (`URDFKIN_UPLOAD_TOKEN`, …), are compared in constant time, and are never logged or
//! printed (their `Debug` is redacted).

use std::path::Path;
use std::sync::Arc;

use axum::http::{header, HeaderMap};
use subtle::ConstantTimeEq;

use super::ApiError;

/// Shortest token accepted (characters): shorter ones are guessable.
pub const MIN_TOKEN_BYTES: usize = 16;

/// A secret token.
#[derive(Clone)]
struct Token(Arc<[u8]>);

impl std::fmt::Debug for Token {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Token(<redacted>)")
    }
}

impl Token {
    fn matches(&self, given: &[u8]) -> bool {
        // Equal lengths are compared in constant time; a length mismatch reveals only that.
        bool::from(self.0.as_ref().ct_eq(given))
    }
}

/// What an action needs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// `POST /robots`.
    Upload,
    /// `DELETE /robots/{id}`.
    Delete,
    /// Exercise answers (`POST /exercises` with `with_answers`).
    Answers,
}

impl Action {
    fn describe(self) -> &'static str {
        match self {
            Action::Upload => "uploading a robot",
            Action::Delete => "deleting a robot",
            Action::Answers => "asking for exercise answers",
        }
    }
}

/// The server's tokens.
#[derive(Debug, Clone, Default)]
pub struct Tokens {
    upload: Option<Token>,
    grader: Option<Token>,
    admin: Option<Token>,
}

/// Where the tokens come from: a file each, or else an environment variable each.
#[derive(Debug, Clone, Default)]
pub struct TokenSources<'a> {
    pub upload_file: Option<&'a Path>,
    pub grader_file: Option<&'a Path>,
    pub admin_file: Option<&'a Path>,
}

/// A token from `file` (its first line, trimmed), else from the environment variable `env`.
fn read_token(what: &str, file: Option<&Path>, env: &str) -> Result<Option<Token>, String> {
    let text = match file {
        // Two sources would leave the administrator guessing which one is in force.
        Some(path) if std::env::var_os(env).is_some() => {
            return Err(format!(
                "the {what} token is given twice, by the file {} and by {env}: keep one",
                path.display()
            ))
        }
        Some(path) => {
            std::fs::read_to_string(path).map_err(|e| format!("{what} token file {}: {e}", path.display()))?
        }
        None => match std::env::var(env) {
            Ok(value) => value,
            Err(_) => return Ok(None),
        },
    };
    let token = text.lines().next().unwrap_or_default().trim();
    if token.chars().count() < MIN_TOKEN_BYTES {
        return Err(format!(
            "the {what} token ({}) is shorter than {MIN_TOKEN_BYTES} characters: use a long random one (openssl rand \
             -hex 32)",
            file.map_or_else(|| env.to_string(), |p| p.display().to_string())
        ));
    }
    Ok(Some(Token(Arc::from(token.as_bytes()))))
}

impl Tokens {
    /// Reads the configured tokens; an unreadable file or a short token is an error.
    pub fn read(sources: &TokenSources) -> Result<Tokens, String> {
        let tokens = Tokens {
            upload: read_token("upload", sources.upload_file, "URDFKIN_UPLOAD_TOKEN")?,
            grader: read_token("grader", sources.grader_file, "URDFKIN_GRADER_TOKEN")?,
            admin: read_token("admin", sources.admin_file, "URDFKIN_ADMIN_TOKEN")?,
        };
        // The upload token is the one handed out widely: equal to a stronger one, it would
        // let every uploader delete.
        if let Some(upload) = &tokens.upload {
            for (name, other) in [("grader", &tokens.grader), ("admin", &tokens.admin)] {
                if other.as_ref().is_some_and(|o| o.0 == upload.0) {
                    return Err(format!(
                        "the upload token is the same as the {name} token: every uploader could delete robots; give \
                         them different tokens (a grader or admin token can upload too)"
                    ));
                }
            }
        }
        Ok(tokens)
    }

    /// Tokens given directly (tests and embedding).
    pub fn new(upload: Option<&str>, grader: Option<&str>, admin: Option<&str>) -> Tokens {
        let token = |t: Option<&str>| t.map(|t| Token(Arc::from(t.as_bytes())));
        Tokens {
            upload: token(upload),
            grader: token(grader),
            admin: token(admin),
        }
    }

    /// Which tokens are configured, for the start-up log (never the tokens themselves).
    pub fn summary(&self) -> String {
        let on = |t: &Option<Token>| if t.is_some() { "token" } else { "none" };
        format!(
            "upload: {}, grader: {}, admin: {}",
            if self.upload.is_some() { "token" } else { "open" },
            on(&self.grader),
            on(&self.admin)
        )
    }

    /// Whether the request's credentials allow `action`: `Ok` when they do, 401 when a
    /// token is missing or wrong, 403 when this server allows the action to no one.
    pub fn authorize(&self, headers: &HeaderMap, action: Action) -> Result<(), ApiError> {
        let accepted: Vec<&Token> = match action {
            Action::Upload => match &self.upload {
                None => return Ok(()),
                Some(upload) => [Some(upload), self.grader.as_ref(), self.admin.as_ref()]
                    .into_iter()
                    .flatten()
                    .collect(),
            },
            Action::Delete | Action::Answers => [self.grader.as_ref(), self.admin.as_ref()]
                .into_iter()
                .flatten()
                .collect(),
        };
        if accepted.is_empty() {
            return Err(ApiError::Forbidden(format!(
                "{} is not enabled on this server: its administrator starts it with --grader-token-file or \
                 --admin-token-file",
                action.describe()
            )));
        }
        let who = if action == Action::Upload {
            "an upload, grader or admin token"
        } else {
            "a grader or admin token"
        };
        let Some(value) = headers.get(header::AUTHORIZATION) else {
            return Err(ApiError::Unauthorized {
                detail: format!(
                    "{} needs {who}: send the header \"Authorization: Bearer <token>\"",
                    action.describe()
                ),
                invalid: false,
            });
        };
        let given = value.as_bytes();
        // The scheme is case-insensitive (RFC 9110).
        let token = (given.len() > 7 && given[..7].eq_ignore_ascii_case(b"bearer ")).then(|| given[7..].trim_ascii());
        let Some(token) = token else {
            // Not Bearer credentials at all: the challenge carries no error code (RFC 6750).
            return Err(ApiError::Unauthorized {
                detail: "the Authorization header must be \"Bearer <token>\"".into(),
                invalid: false,
            });
        };
        // Every accepted token is compared, so the time does not tell which one nearly matched.
        let matched = accepted.iter().fold(false, |found, t| t.matches(token) | found);
        // A known token of a lesser role: the client is who it says, and may not do this.
        let lesser = action != Action::Upload && self.upload.as_ref().is_some_and(|t| t.matches(token));
        if matched {
            Ok(())
        } else if lesser {
            Err(ApiError::InsufficientScope(format!(
                "the upload token does not allow {}: it needs a grader or admin token",
                action.describe()
            )))
        } else {
            Err(ApiError::Unauthorized {
                detail: format!("the token is not valid for {}", action.describe()),
                invalid: true,
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with(token: Option<&str>) -> HeaderMap {
        let mut headers = HeaderMap::new();
        if let Some(t) = token {
            headers.insert(header::AUTHORIZATION, t.parse().unwrap());
        }
        headers
    }

    #[test]
    fn each_action_takes_its_tokens() {
        let upload = "u".repeat(20);
        let grader = "g".repeat(20);
        let admin = "a".repeat(20);
        let tokens = Tokens::new(Some(&upload), Some(&grader), Some(&admin));
        let bearer = |t: &str| with(Some(&format!("Bearer {t}")));
        for t in [&upload, &grader, &admin] {
            assert!(tokens.authorize(&bearer(t), Action::Upload).is_ok());
        }
        assert!(matches!(
            tokens.authorize(&bearer(&upload), Action::Delete),
            Err(ApiError::InsufficientScope(_))
        ));
        assert!(tokens.authorize(&bearer(&grader), Action::Delete).is_ok());
        assert!(tokens.authorize(&bearer(&admin), Action::Answers).is_ok());
        assert!(matches!(
            tokens.authorize(&with(None), Action::Upload),
            Err(ApiError::Unauthorized { invalid: false, .. })
        ));
        assert!(matches!(
            tokens.authorize(&bearer("wrong-token-of-some-length"), Action::Upload),
            Err(ApiError::Unauthorized { invalid: true, .. })
        ));
        assert!(matches!(
            tokens.authorize(&with(Some(&format!("Basic {admin}"))), Action::Delete),
            Err(ApiError::Unauthorized { invalid: false, .. })
        ));
        assert!(tokens
            .authorize(&with(Some(&format!("BEARER {admin}"))), Action::Delete)
            .is_ok());
        // A prefix of a token is not the token.
        assert!(tokens.authorize(&bearer(&admin[..19]), Action::Delete).is_err());
    }

    #[test]
    fn without_tokens_uploads_are_open_and_the_rest_refused() {
        let open = Tokens::default();
        assert!(open.authorize(&with(None), Action::Upload).is_ok());
        assert!(matches!(
            open.authorize(&with(None), Action::Delete),
            Err(ApiError::Forbidden(_))
        ));
        assert!(matches!(
            open.authorize(&with(None), Action::Answers),
            Err(ApiError::Forbidden(_))
        ));
        assert!(!format!("{:?}", Tokens::new(Some("secret-secret-secret"), None, None)).contains("secret"));
    }

    #[test]
    fn short_or_missing_token_files_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let short = dir.path().join("short");
        std::fs::write(&short, "abc\n").unwrap();
        let sources = TokenSources {
            admin_file: Some(&short),
            ..TokenSources::default()
        };
        assert!(Tokens::read(&sources).unwrap_err().contains("shorter than 16"));
        let good = dir.path().join("good");
        std::fs::write(&good, format!("{}\n", "x".repeat(32))).unwrap();
        let sources = TokenSources {
            admin_file: Some(&good),
            ..TokenSources::default()
        };
        assert!(Tokens::read(&sources).is_ok());
        let missing = dir.path().join("missing");
        let sources = TokenSources {
            grader_file: Some(&missing),
            ..TokenSources::default()
        };
        assert!(Tokens::read(&sources).unwrap_err().contains("grader token file"));
    }

    #[test]
    fn an_upload_token_equal_to_a_stronger_one_stops_the_start() {
        let dir = tempfile::tempdir().unwrap();
        let same = "the-same-token-0123456789";
        let (upload, grader) = (dir.path().join("upload"), dir.path().join("grader"));
        std::fs::write(&upload, same).unwrap();
        std::fs::write(&grader, format!("{same}\n")).unwrap();
        let error = Tokens::read(&TokenSources {
            upload_file: Some(&upload),
            grader_file: Some(&grader),
            admin_file: None,
        })
        .unwrap_err();
        assert!(error.contains("the same as the grader token"), "{error}");
        assert!(!error.contains(same), "a token must never be echoed: {error}");
    }
}
