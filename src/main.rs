//! The `urdfkin` binary: `serve` (the default: bind, serve until SIGTERM or Ctrl-C), `grade`
//! (grade a file of submissions without a server, with the endpoint's code) and `openapi`.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};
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
    Serve(Config),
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
    /// `tolerance`, `submissions`, …); `-` reads standard input.
    #[arg(long)]
    submissions: PathBuf,
    /// `table` (default), `json`, `gradescope`, `junit` or `csv`.
    #[arg(long, default_value = "table")]
    format: String,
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

/// `urdfkin grade`: prints the verdicts; exit status 0 when graded, 2 when it cannot be.
fn grade(args: GradeArgs) -> ExitCode {
    let fail = |message: String| {
        eprintln!("urdfkin grade: {message}");
        ExitCode::from(2)
    };
    let (text, name) = match &args.robot {
        Some(path) => match std::fs::read(path) {
            Ok(bytes) => (bytes, path.display().to_string()),
            Err(e) => return fail(format!("cannot read {}: {e}", path.display())),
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
        Ok(body) => body,
        Err(e) => return fail(format!("cannot read {}: {e}", args.submissions.display())),
    };
    let format = match args.format.as_str() {
        "table" => None,
        other => match GradeFormat::choose(Some(other), None) {
            Ok(format) => Some(format),
            Err(e) => return fail(e),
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
    let response = match urdfkin::api::routes::grade::grade_request(robot.robot(), &chain, &name, request, None) {
        Ok(response) => response,
        Err(e) => return fail(problem(e)),
    };
    match format {
        None => emit(&grade_formats::table(&response)),
        Some(format) => emit(&(grade_formats::render(&response, format) + "\n")),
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
        Some(Command::Serve(config)) => config,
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
    tracing_subscriber::fmt()
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stdout()))
        .with_env_filter(EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info,tower_http=info")))
        .init();
    let listener = match tokio::net::TcpListener::bind(config.addr).await {
        Ok(listener) => listener,
        Err(e) => {
            tracing::error!(addr = %config.addr, error = %e, "cannot bind");
            return ExitCode::FAILURE;
        }
    };
    match app::serve(listener, config, shutdown_signal()).await {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            tracing::error!(error = %e, "server failed");
            ExitCode::FAILURE
        }
    }
}
