//! The `urdfkin` binary: `serve` (the default: bind, serve until SIGTERM or Ctrl-C), `grade`
//! (grade a file of submissions without a server, with the endpoint's code) and `openapi`.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};
use tracing_subscriber::util::SubscriberInitExt;
use tracing_subscriber::EnvFilter;
use urdfkin::api::dto::grade::GradeRequest;
use urdfkin::api::grade_formats::{self, GradeFormat};
use urdfkin::app::{self, Config};
use urdfkin::kinematics::RobotKinematics;
use urdfkin::model::{urdf, ScanLimits};

/// The command line: a subcommand, or the server's flags alone (`serve` is the default).
#[derive(Debug, Parser)]
#[command(
    name = "urdfkin",
    version,
    about = "Forward and inverse kinematics, dynamics and grading for any URDF robot over HTTP/JSON",
    args_conflicts_with_subcommands = true
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    serve: Config,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Serve the API, the dashboard and Swagger UI (the default).
    Serve(Box<Config>),
    /// Grade a file of submissions without a server, with the same code as POST /grade.
    Grade(GradeArgs),
    /// Print the OpenAPI document.
    Openapi,
}

#[derive(Debug, Args)]
struct GradeArgs {
    /// The robot's URDF file; default the built-in course cobot.
    #[arg(long)]
    robot: Option<PathBuf>,
    /// The submissions: a JSON document shaped as POST /grade's body (`kind`, `base`, `tip`,
    /// `tolerance`, `submissions`, …), or a CSV file with one submission per row (columns
    /// `id`, `q`, `target`, `submitted`, …); `-` reads standard input.
    #[arg(long)]
    submissions: PathBuf,
    /// How to read the submissions: `json` or `csv`; default from the file's extension
    /// (JSON for standard input).
    #[arg(long)]
    input: Option<String>,
    /// The kind of answer (`fk`, `ik`, `id`, `gravity`, `mass_matrix`), for a file that does
    /// not say.
    #[arg(long)]
    kind: Option<String>,
    /// The chain's base link, for a file that does not say.
    #[arg(long)]
    base: Option<String>,
    /// The chain's tip link, for a file that does not say.
    #[arg(long)]
    tip: Option<String>,
    /// `rad` or `deg`, for a file that does not say.
    #[arg(long)]
    angle_unit: Option<String>,
    /// `table` (default), `json`, `gradescope`, `junit` or `csv`.
    #[arg(long, default_value = "table")]
    format: String,
}

/// The flags that fill in a request's top-level fields.
fn settings(args: &GradeArgs) -> serde_json::Map<String, serde_json::Value> {
    [
        ("kind", &args.kind),
        ("base", &args.base),
        ("tip", &args.tip),
        ("angle_unit", &args.angle_unit),
    ]
    .into_iter()
    .filter_map(|(name, value)| Some((name.to_string(), serde_json::Value::from(value.clone()?))))
    .collect()
}

/// The submissions file as a `POST /grade` body: JSON as it is (flags fill in what it does
/// not say, and must agree with what it does), CSV through its columns.
fn request_body(args: &GradeArgs, bytes: &[u8]) -> Result<Vec<u8>, String> {
    let csv = match args.input.as_deref() {
        Some("csv") => true,
        Some("json") => false,
        Some(other) => return Err(format!("--input is json or csv, not \"{other}\"")),
        None => args
            .submissions
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("csv")),
    };
    if csv {
        let body = urdfkin::api::grade_csv::request_body(bytes, settings(args))
            .map_err(|e| format!("{}: {e}", args.submissions.display()))?;
        return Ok(body.to_string().into_bytes());
    }
    let text = bytes.strip_prefix("\u{feff}".as_bytes()).unwrap_or(bytes);
    let first = text.iter().find(|b| !b.is_ascii_whitespace());
    let first_line = text.split(|&b| b == b'\n').next().unwrap_or_default();
    if first.is_some_and(|&b| b != b'{') && (first_line.contains(&b',') || first_line.contains(&b';')) {
        return Err(format!(
            "{}: this looks like CSV, not JSON: name the file .csv or add --input csv",
            args.submissions.display()
        ));
    }
    let flags = settings(args);
    if flags.is_empty() {
        return Ok(bytes.to_vec());
    }
    // Only to merge the flags: the request itself is parsed from the merged text below.
    let mut value: serde_json::Value =
        serde_json::from_slice(bytes.strip_prefix("\u{feff}".as_bytes()).unwrap_or(bytes))
            .map_err(|e| format!("{}: not JSON: {e}", args.submissions.display()))?;
    let object = value
        .as_object_mut()
        .ok_or_else(|| format!("{}: expected a JSON object", args.submissions.display()))?;
    for (name, flag) in flags {
        match object.get(&name) {
            Some(given) if *given != flag => {
                return Err(format!(
                    "--{} {} disagrees with the file's \"{name}\": {given}",
                    name.replace('_', "-"),
                    flag
                ))
            }
            _ => {
                object.insert(name, flag);
            }
        }
    }
    Ok(value.to_string().into_bytes())
}

/// Reads a file, or standard input for `-`.
fn read(path: &PathBuf) -> std::io::Result<Vec<u8>> {
    if path.as_os_str() == "-" {
        let mut bytes = Vec::new();
        std::io::Read::read_to_end(&mut std::io::stdin(), &mut bytes)?;
        Ok(bytes)
    } else {
        std::fs::read(path)
    }
}

/// `urdfkin grade`: prints the verdicts. Exit status 0 when every submission passes, 1 when
/// one fails or cannot be graded, 2 when the file cannot be graded at all.
fn grade(args: GradeArgs) -> ExitCode {
    let fail = |message: String| {
        eprintln!("urdfkin grade: {message}");
        ExitCode::from(2)
    };
    let (text, name) = match &args.robot {
        Some(path) => match std::fs::read(path) {
            Ok(bytes) => (bytes, path.display().to_string()),
            Err(e) => {
                let hint = if path.extension().is_none() && !path.exists() {
                    " (--robot takes a URDF file; leave it out for the built-in course cobot)"
                } else {
                    ""
                };
                return fail(format!("cannot read {}: {e}{hint}", path.display()));
            }
        },
        None => (
            urdfkin::store::COBOT_URDF.as_bytes().to_vec(),
            urdfkin::store::COBOT_ID.to_string(),
        ),
    };
    let robot = match urdf::parse(&text, &ScanLimits::default()) {
        Ok(robot) => RobotKinematics::new(robot),
        Err(e) => return fail(format!("{name}: {e}")),
    };
    let body = match read(&args.submissions) {
        Ok(bytes) => match request_body(&args, &bytes) {
            Ok(body) => body,
            Err(e) => return fail(e),
        },
        Err(e) => return fail(format!("cannot read {}: {e}", args.submissions.display())),
    };
    let format = match args.format.as_str() {
        "table" => None,
        other => match GradeFormat::choose(Some(other), None) {
            Ok(format) => Some(format),
            Err(_) => {
                return fail(format!(
                    "unknown format \"{other}\"; expected table, json, gradescope, junit or csv"
                ))
            }
        },
    };
    let problem = |e: urdfkin::api::ApiError| {
        let p = e.problem();
        let fields: Vec<String> = p.errors.iter().map(|f| format!("{}: {}", f.name, f.reason)).collect();
        if fields.is_empty() {
            p.detail
        } else {
            fields.join("; ")
        }
    };
    let request: GradeRequest = match urdfkin::api::extract::parse_json(&body) {
        Ok(request) => request,
        Err(e) => return fail(format!("{}: {}", args.submissions.display(), problem(e))),
    };
    let chain = match robot.chain(request.base.as_deref(), request.tip.as_deref()) {
        Ok(chain) => chain,
        Err(e) => return fail(e.to_string()),
    };
    let workers = std::thread::available_parallelism().map_or(1, |n| n.get());
    let response = match urdfkin::api::routes::grade::grade_request(
        robot.robot(),
        &chain,
        &name,
        request,
        None,
        usize::MAX,
        workers,
    ) {
        Ok(response) => response,
        Err(e) => return fail(problem(e)),
    };
    let written = match format {
        None => emit(&grade_formats::table(&response)),
        Some(format) => emit(&(grade_formats::render(&response, format) + "\n")),
    };
    if written != ExitCode::SUCCESS || response.all_pass() {
        written
    } else {
        ExitCode::from(1)
    }
}

/// Writes `text` to standard output; a reader that stopped early (`| head`) is no error.
fn emit(text: &str) -> ExitCode {
    use std::io::Write;
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("urdfkin: cannot write the output: {e}");
            ExitCode::FAILURE
        }
    }
}

fn print_openapi() -> ExitCode {
    match urdfkin::api::openapi::document().to_pretty_json() {
        Ok(json) => emit(&(json + "\n")),
        Err(e) => {
            eprintln!("cannot render the OpenAPI document: {e}");
            ExitCode::FAILURE
        }
    }
}

async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let terminate = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut signal) => {
                signal.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let terminate = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => {},
        _ = terminate => {},
    }
    tracing::info!("shutting down");
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let config = match cli.command {
        Some(Command::Grade(args)) => return grade(args),
        Some(Command::Openapi) => return print_openapi(),
        Some(Command::Serve(config)) => *config,
        None => cli.serve,
    };
    if config.print_openapi {
        return print_openapi();
    }
    match tokio::runtime::Runtime::new() {
        Ok(runtime) => runtime.block_on(serve(config)),
        Err(e) => {
            eprintln!("cannot start the runtime: {e}");
            ExitCode::FAILURE
        }
    }
}

async fn serve(config: Config) -> ExitCode {
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info"));
    // Log lines are written by a thread of their own, in batches a few milliseconds apart: a
    // request's line costs a copy into memory, not a write(2) or a wake-up of that thread
    // (see `log_writer`). Nothing is dropped, and the guard writes what is left when `serve`
    // returns.
    let ansi = std::io::IsTerminal::is_terminal(&std::io::stdout());
    let (writer, _flush_on_exit) = match urdfkin::log_writer::batched(std::io::stdout(), "log-writer") {
        Ok(pair) => pair,
        Err(e) => {
            eprintln!("cannot start the log's thread: {e}");
            return ExitCode::FAILURE;
        }
    };
    match config.log_format {
        app::LogFormat::Json => app::json_log_subscriber(filter, writer).init(),
        app::LogFormat::Text => tracing_subscriber::fmt()
            .with_ansi(ansi)
            .with_env_filter(filter)
            .with_writer(writer)
            .init(),
    }
    // The store loads before the port is bound: a client never waits on a server that is
    // still starting.
    let state = match app::build_state(&config) {
        Ok(state) => state,
        Err(e) => {
            tracing::error!(error = %e, "cannot start");
            return ExitCode::FAILURE;
        }
    };
    let listener = match tokio::net::TcpListener::bind(config.addr).await {
        Ok(listener) => listener,
        Err(e) => {
            tracing::error!(addr = %config.addr, error = %e, "cannot bind");
            return ExitCode::FAILURE;
        }
    };
    match app::serve_state(listener, state, config, shutdown_signal()).await {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            tracing::error!(error = %e, "server failed");
            ExitCode::FAILURE
        }
    }
}
