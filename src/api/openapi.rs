//! The OpenAPI document, generated from the handlers.

use utoipa::OpenApi;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use super::routes::{dynamics, fk, grade, health, ik, jacobian, robots};
use super::AppState;

#[derive(OpenApi)]
#[openapi(
    info(
        title = "urdfkin",
        description = "Forward and inverse kinematics, and rigid-body dynamics, for any URDF robot over HTTP/JSON.\n\n\
            Units: metres, radians, kilograms. Matrices are row-major arrays of rows; quaternions are \
            `{\"w\",\"x\",\"y\",\"z\"}`; RPY is `[roll, pitch, yaw]` with R = Rz(yaw)·Ry(pitch)·Rx(roll). \
            Errors are RFC 9457 `application/problem+json` documents with a stable `code`.",
        license(name = "MIT OR Apache-2.0")
    ),
    tags(
        (name = "robots", description = "Upload and inspect URDF robots"),
        (name = "kinematics", description = "Forward and inverse kinematics, Jacobians"),
        (name = "grading", description = "Verdicts on students' FK, IK and dynamics answers"),
        (name = "dynamics", description = "Inverse and forward dynamics, gravity torques, the mass matrix, from the URDF's inertials"),
        (name = "service", description = "Health and readiness"),
    ),
    modifiers(&BearerScheme)
)]
struct ApiDoc;

/// The `bearer` security scheme: `Authorization: Bearer <token>` for uploads (when the
/// server requires a token), deletions and exercise answers.
struct BearerScheme;

impl utoipa::Modify for BearerScheme {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        use utoipa::openapi::security::{Http, HttpAuthScheme, SecurityScheme};
        let components = openapi.components.get_or_insert_with(Default::default);
        components.add_security_scheme("bearer", SecurityScheme::Http(Http::new(HttpAuthScheme::Bearer)));
    }
}

/// The API routes with their OpenAPI description.
pub fn router() -> OpenApiRouter<AppState> {
    OpenApiRouter::with_openapi(ApiDoc::openapi())
        .routes(routes!(robots::create_robot, robots::list_robots))
        .routes(routes!(robots::get_robot, robots::delete_robot))
        .routes(routes!(robots::get_robot_urdf))
        .routes(routes!(fk::compute_fk))
        .routes(routes!(ik::solve_ik))
        .routes(routes!(jacobian::compute_jacobian))
        .routes(routes!(dynamics::inverse_dynamics))
        .routes(routes!(dynamics::gravity_torques))
        .routes(routes!(dynamics::mass_matrix))
        .routes(routes!(dynamics::nonlinear_effects))
        .routes(routes!(dynamics::forward_dynamics))
        .routes(routes!(grade::grade))
        .routes(routes!(grade::exercises))
        .routes(routes!(health::get_health))
        .routes(routes!(health::get_ready))
        .routes(routes!(super::metrics::get_metrics))
}

/// The OpenAPI document as served at `/openapi.json`.
pub fn document() -> utoipa::openapi::OpenApi {
    router().split_for_parts().1
}
