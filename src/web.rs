//! The dashboard: static HTML, CSS and ES modules from `static/`, embedded in the binary
//! (release builds carry the files; debug builds read them from the source tree).
//!
//! Every asset goes out with a strict Content Security Policy: scripts, styles and requests
//! only from this origin, no inline script but the page's import map (allowed by its hash),
//! no inline style, no plugins, no framing.

use axum::http::{header, HeaderMap, HeaderValue, Method, StatusCode, Uri};
use axum::response::{IntoResponse, Response};
use rust_embed::RustEmbed;

use crate::api::ApiError;

#[derive(RustEmbed)]
#[folder = "static/"]
struct Assets;

/// The policy sent with every dashboard asset: nothing inline, nothing from elsewhere. (The
/// vendored three.js addons import `three` by relative path, so no inline import map is
/// needed; see `static/vendor/three/README.md`.)
pub const CONTENT_SECURITY_POLICY: &str = "default-src 'self'; \
     script-src 'self'; \
     style-src 'self'; img-src 'self' data: blob:; connect-src 'self'; object-src 'none'; \
     base-uri 'none'; form-action 'self'; frame-ancestors 'none'";

/// The media type of an asset, from its file name; text types say they are UTF-8.
fn content_type(mimetype: &str) -> HeaderValue {
    let textual = mimetype.starts_with("text/") || matches!(mimetype, "application/javascript" | "image/svg+xml");
    let value = if textual && !mimetype.contains("charset") {
        HeaderValue::from_str(&format!("{mimetype}; charset=utf-8"))
    } else {
        HeaderValue::from_str(mimetype)
    };
    value.unwrap_or(HeaderValue::from_static("application/octet-stream"))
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
    let content_type = content_type(asset.metadata.mimetype());
    let mut response = if not_modified {
        StatusCode::NOT_MODIFIED.into_response()
    } else {
        // The binary's own bytes (release builds) are sent from where they are, not copied
        // (axum's answer for a borrowed `Cow`), and not counted as an answer its client could
        // pile up unread.
        let shared = matches!(asset.data, std::borrow::Cow::Borrowed(_));
        let mut response = asset.data.into_response();
        if shared {
            response.extensions_mut().insert(crate::api::unread::SharedBytes);
        }
        response
    };
    let h = response.headers_mut();
    h.insert(header::CONTENT_TYPE, content_type);
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-cache"));
    h.insert(
        header::CONTENT_SECURITY_POLICY,
        HeaderValue::from_static(CONTENT_SECURITY_POLICY),
    );
    h.insert(header::X_CONTENT_TYPE_OPTIONS, HeaderValue::from_static("nosniff"));
    h.insert(header::REFERRER_POLICY, HeaderValue::from_static("no-referrer"));
    if let Ok(value) = HeaderValue::from_str(&etag) {
        h.insert(header::ETAG, value);
    }
    response
}

#[cfg(test)]
mod tests {
    use super::*;

    fn text(path: &str) -> String {
        String::from_utf8(Assets::get(path).unwrap().data.into_owned()).unwrap()
    }

    async fn get(path: &str) -> Response {
        serve_asset(Method::GET, path.parse().unwrap(), HeaderMap::new()).await
    }

    fn header<'a>(response: &'a Response, name: &str) -> &'a str {
        response
            .headers()
            .get(name)
            .unwrap_or_else(|| panic!("no {name} header"))
            .to_str()
            .unwrap()
    }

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
            let text = text(&path);
            assert!(
                !text.contains("https://") && !text.contains("http://"),
                "{path} references a remote URL"
            );
        }
    }

    #[tokio::test]
    async fn every_asset_carries_the_policy_and_the_hardening_headers() {
        for path in [
            "/",
            "/index.html",
            "/js/main.js",
            "/css/app.css",
            "/vendor/three/three.module.js",
        ] {
            let response = get(path).await;
            assert_eq!(response.status(), StatusCode::OK, "{path}");
            assert_eq!(
                header(&response, "content-security-policy"),
                CONTENT_SECURITY_POLICY,
                "{path}"
            );
            assert_eq!(header(&response, "x-content-type-options"), "nosniff", "{path}");
            assert_eq!(header(&response, "referrer-policy"), "no-referrer", "{path}");
        }
        // A revalidation answer carries them too.
        let etag = header(&get("/").await, "etag").to_string();
        let mut headers = HeaderMap::new();
        headers.insert(header::IF_NONE_MATCH, HeaderValue::from_str(&etag).unwrap());
        let response = serve_asset(Method::GET, "/".parse().unwrap(), headers).await;
        assert_eq!(response.status(), StatusCode::NOT_MODIFIED);
        assert_eq!(header(&response, "content-security-policy"), CONTENT_SECURITY_POLICY);
    }

    #[test]
    fn the_policy_is_strict() {
        let directives: Vec<&str> = CONTENT_SECURITY_POLICY.split(';').map(str::trim).collect();
        for want in [
            "default-src 'self'",
            "style-src 'self'",
            "img-src 'self' data: blob:",
            "connect-src 'self'",
            "object-src 'none'",
            "base-uri 'none'",
            "form-action 'self'",
            "frame-ancestors 'none'",
        ] {
            assert!(directives.contains(&want), "missing {want}");
        }
        assert!(
            directives.contains(&"script-src 'self'"),
            "scripts from this origin only"
        );
        assert!(!CONTENT_SECURITY_POLICY.contains("unsafe"), "no unsafe-* source");
    }

    #[tokio::test]
    async fn assets_are_served_with_their_media_types() {
        for (path, want) in [
            ("/", "text/html; charset=utf-8"),
            ("/js/main.js", "text/javascript; charset=utf-8"),
            ("/vendor/three/three.module.js", "text/javascript; charset=utf-8"),
            ("/css/app.css", "text/css; charset=utf-8"),
        ] {
            assert_eq!(header(&get(path).await, "content-type"), want, "{path}");
        }
        assert_eq!(content_type("image/png"), "image/png");
        assert_eq!(content_type("application/json"), "application/json");
        assert_eq!(
            content_type("application/javascript"),
            "application/javascript; charset=utf-8"
        );
        assert_eq!(content_type("image/svg+xml"), "image/svg+xml; charset=utf-8");
    }

    /// The page has no inline script, no inline style and no event-handler attributes (the
    /// policy would block them anyway).
    #[test]
    fn the_page_needs_nothing_inline() {
        let lower = text("index.html").to_ascii_lowercase();
        let mut rest = lower.as_str();
        while let Some(start) = rest.find("<script") {
            let open_end = start + rest[start..].find('>').unwrap() + 1;
            let tag = &rest[start..open_end];
            assert!(tag.contains(" src="), "inline script {tag}");
            rest = &rest[open_end..];
        }
        assert!(!lower.contains("<style"), "a <style> block");
        assert!(!lower.contains(" style="), "a style attribute");
        for handler in ["onclick", "onload", "onerror", "onchange", "oninput", "onsubmit"] {
            assert!(!lower.contains(&format!("{handler}=")), "an {handler} attribute");
        }
        assert!(!lower.contains("javascript:"), "a javascript: URL");
    }

    /// No script builds HTML from strings: data reaches the page as text only.
    #[test]
    fn the_scripts_never_parse_html_strings() {
        for path in Assets::iter().filter(|p| p.starts_with("js/")) {
            let text = text(&path);
            for sink in [
                "innerHTML",
                "outerHTML",
                "insertAdjacentHTML",
                "document.write",
                "createContextualFragment",
                "DOMParser",
                "srcdoc",
                "eval(",
                "new Function(",
            ] {
                assert!(!text.contains(sink), "{path} uses {sink}");
            }
        }
    }
}
