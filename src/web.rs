//! The dashboard: static HTML, CSS and ES modules from `static/`, embedded in the binary
//! (release builds carry the files; debug builds read them from the source tree).

use axum::http::{header, HeaderMap, HeaderValue, Method, StatusCode, Uri};
use axum::response::{IntoResponse, Response};
use rust_embed::RustEmbed;

use crate::api::ApiError;

#[derive(RustEmbed)]
#[folder = "static/"]
struct Assets;

fn content_type(path: &str) -> &'static str {
    match path.rsplit_once('.').map(|(_, ext)| ext) {
        Some("html") => "text/html; charset=utf-8",
        Some("js") => "text/javascript; charset=utf-8",
        Some("css") => "text/css; charset=utf-8",
        Some("json") => "application/json",
        Some("png") => "image/png",
        Some("svg") => "image/svg+xml",
        Some("ico") => "image/x-icon",
        _ => "text/plain; charset=utf-8",
    }
}

/// Serves `/` and every file under `static/`; anything else is a 404 problem document.
pub async fn serve_asset(method: Method, uri: Uri, headers: HeaderMap) -> Response {
    let path = uri.path().trim_start_matches('/');
    let path = if path.is_empty() { "index.html" } else { path };
    let asset = (method == Method::GET || method == Method::HEAD)
        .then(|| Assets::get(path))
        .flatten();
    let Some(asset) = asset else {
        return ApiError::NoRoute(format!("{method} {}", uri.path())).into_response();
    };
    let etag = format!("\"{}\"", hex::encode(&asset.metadata.sha256_hash()[..12]));
    let not_modified = headers.get(header::IF_NONE_MATCH).and_then(|v| v.to_str().ok()) == Some(etag.as_str());
    let mut response = if not_modified {
        StatusCode::NOT_MODIFIED.into_response()
    } else {
        asset.data.into_owned().into_response()
    };
    let h = response.headers_mut();
    h.insert(header::CONTENT_TYPE, HeaderValue::from_static(content_type(path)));
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-cache"));
    h.insert("x-content-type-options", HeaderValue::from_static("nosniff"));
    if let Ok(value) = HeaderValue::from_str(&etag) {
        h.insert(header::ETAG, value);
    }
    response
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_dashboard_and_its_vendored_libraries_are_embedded() {
        for path in [
            "index.html",
            "css/app.css",
            "js/main.js",
            "js/api.js",
            "js/viewer.js",
            "vendor/three/three.module.js",
            "vendor/three/three.core.js",
            "vendor/three/addons/controls/OrbitControls.js",
            "vendor/three/LICENSE",
        ] {
            assert!(Assets::get(path).is_some(), "{path} is not embedded");
        }
        // No asset loads anything from the internet.
        for path in Assets::iter().filter(|p| p.ends_with(".html") || p.starts_with("js/")) {
            let text = String::from_utf8(Assets::get(&path).unwrap().data.into_owned()).unwrap();
            assert!(
                !text.contains("https://") && !text.contains("http://"),
                "{path} references a remote URL"
            );
        }
    }
}
