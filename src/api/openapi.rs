//! The OpenAPI document, generated from the handlers, then given the rules the derives
//! cannot state: "exactly one of" a single input and a batch, one request schema per
//! dynamics endpoint (each with only the fields it reads), and the exercise categories of
//! each kind.

use serde_json::{json, Value};
use utoipa::openapi::{Ref, RefOr};
use utoipa::OpenApi;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use super::dto::json_schema;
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
    let mut router = OpenApiRouter::with_openapi(ApiDoc::openapi())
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
        .routes(routes!(super::metrics::get_metrics));
    // After the routes: their schemas are in the document only once they are added.
    contract(router.get_openapi_mut());
    router
}

/// The OpenAPI document as served at `/openapi.json`.
pub fn document() -> utoipa::openapi::OpenApi {
    router().split_for_parts().1
}

/// One branch of an "exactly one of": the fields it requires (and may not be `null`), and
/// those it leaves out (or `null`).
struct Branch<'a> {
    title: &'a str,
    present: &'a [&'a str],
    absent: &'a [&'a str],
}

/// The rules the derives cannot state, applied to the generated document.
fn contract(openapi: &mut utoipa::openapi::OpenApi) {
    let schemas = &mut openapi.components.get_or_insert_with(Default::default).schemas;
    let mut take = |name: &str| -> Value {
        let schema = schemas
            .remove(name)
            .unwrap_or_else(|| panic!("the document has no {name} schema"));
        serde_json::to_value(schema).expect("a schema is JSON")
    };
    let fk = take("FkRequest");
    let ik = take("IkRequest");
    let grade = take("GradeRequest");
    let dynamics = take("DynamicsRequest");
    let exercises = take("ExercisesRequest");
    schemas.remove("ExerciseKind");
    let mut put = |name: &str, schema: Value| {
        schemas.insert(name.to_string(), json_schema(schema));
    };
    put("ExercisesRequest", exercises_by_kind(exercises));
    put(
        "FkRequest",
        exactly_one(
            fk,
            &[
                Branch {
                    title: "One configuration (`q`)",
                    present: &["q"],
                    absent: &["qs"],
                },
                Branch {
                    title: "A batch (`qs`)",
                    present: &["qs"],
                    absent: &["q"],
                },
            ],
        ),
    );
    put(
        "IkRequest",
        exactly_one(
            ik,
            &[
                Branch {
                    title: "One target (`target`)",
                    present: &["target"],
                    absent: &["targets"],
                },
                Branch {
                    title: "A batch (`targets`)",
                    present: &["targets"],
                    absent: &["target"],
                },
            ],
        ),
    );
    put(
        "GradeRequest",
        exactly_one(
            grade,
            &[
                Branch {
                    title: "One submission (its fields at the top level)",
                    present: &["submitted"],
                    absent: &["submissions"],
                },
                Branch {
                    title: "A batch (`submissions`)",
                    present: &["submissions"],
                    absent: &["id", "q", "qd", "qdd", "target", "submitted"],
                },
            ],
        ),
    );
    for endpoint in &DYNAMICS {
        let example = request_example(openapi, endpoint.path);
        let schema = dynamics_request(&dynamics, endpoint, example);
        let components = openapi.components.get_or_insert_with(Default::default);
        components
            .schemas
            .insert(endpoint.schema.to_string(), json_schema(schema));
        let operation = openapi
            .paths
            .paths
            .get_mut(endpoint.path)
            .and_then(|item| item.post.as_mut())
            .unwrap_or_else(|| panic!("the document has no POST {}", endpoint.path));
        let content = operation
            .request_body
            .as_mut()
            .and_then(|body| body.content.get_mut("application/json"))
            .unwrap_or_else(|| panic!("POST {} takes no JSON", endpoint.path));
        content.schema = Some(RefOr::Ref(Ref::from_schema_name(endpoint.schema)));
    }
}

/// `POST /exercises`'s request as `oneOf` by `kind`: the `unreachable` category is for `ik`
/// alone.
fn exercises_by_kind(object: Value) -> Value {
    let mut top = json!({});
    for key in ["description", "example"] {
        if let Some(value) = object.get(key) {
            top[key] = value.clone();
        }
    }
    let branch = |title: &str, kinds: &[&str], categories: Value| {
        let mut schema = object.clone();
        let fields = schema.as_object_mut().expect("a request schema is an object");
        fields.remove("description");
        fields.remove("example");
        fields.insert("title".into(), json!(title));
        let properties = &mut fields["properties"];
        let description = properties["kind"]["description"].clone();
        properties["kind"] = json!({"type": "string", "enum": kinds, "description": description});
        properties["include"]["items"] = categories;
        schema
    };
    let all = json!({"$ref": "#/components/schemas/ExerciseCategory"});
    let reachable = json!({"type": "string", "enum": ["generic", "near_singular", "singular", "boundary"]});
    top["oneOf"] = json!([
        branch("IK exercises", &["ik"], all),
        branch(
            "FK or inverse-dynamics exercises (no `unreachable`)",
            &["fk", "id"],
            reachable
        ),
    ]);
    top
}

/// A dynamics endpoint: its path, its request schema's name and the fields of a state it
/// reads besides `q`.
struct DynamicsEndpoint {
    path: &'static str,
    schema: &'static str,
    reads: &'static [&'static str],
}

const DYNAMICS: [DynamicsEndpoint; 5] = [
    DynamicsEndpoint {
        path: "/id",
        schema: "InverseDynamicsRequest",
        reads: &["qd", "qdd"],
    },
    DynamicsEndpoint {
        path: "/gravity",
        schema: "GravityRequest",
        reads: &[],
    },
    DynamicsEndpoint {
        path: "/mass-matrix",
        schema: "MassMatrixRequest",
        reads: &[],
    },
    DynamicsEndpoint {
        path: "/nle",
        schema: "NonlinearEffectsRequest",
        reads: &["qd"],
    },
    DynamicsEndpoint {
        path: "/fd",
        schema: "ForwardDynamicsRequest",
        reads: &["qd", "tau"],
    },
];

/// The fields of one joint state.
const STATE_FIELDS: [&str; 3] = ["qd", "qdd", "tau"];

/// The first example of an operation's JSON body.
fn request_example(openapi: &utoipa::openapi::OpenApi, path: &str) -> Option<Value> {
    let body = openapi.paths.paths.get(path)?.post.as_ref()?.request_body.as_ref()?;
    let content = serde_json::to_value(body.content.get("application/json")?).ok()?;
    content.get("example").cloned().or_else(|| {
        content
            .get("examples")?
            .as_object()?
            .values()
            .next()?
            .get("value")
            .cloned()
    })
}

/// The request schema of one dynamics endpoint: `DynamicsRequest` with only the fields it
/// reads, one state or `samples`.
fn dynamics_request(shared: &Value, endpoint: &DynamicsEndpoint, example: Option<Value>) -> Value {
    let mut object = shared.clone();
    let properties = object["properties"]
        .as_object_mut()
        .expect("DynamicsRequest has properties");
    for field in STATE_FIELDS {
        if !endpoint.reads.contains(&field) {
            properties.remove(field);
        }
    }
    let mut state: Vec<&str> = vec!["q"];
    state.extend(endpoint.reads);
    let names = match state.as_slice() {
        [q] => format!("`{q}`"),
        [rest @ .., last] => format!(
            "{} and `{last}`",
            rest.iter().map(|f| format!("`{f}`")).collect::<Vec<_>>().join(", ")
        ),
        [] => unreachable!("a state has q"),
    };
    let description = format!(
        "`POST {}`: one joint state ({names}) or a batch of them in `samples`; no other state field.\n\n\
         Rotational joints are in `angle_unit` (rad, rad/s, rad/s², or degrees), prismatic ones in m, m/s, m/s². \
         Torques are N·m (N for prismatic joints) whatever the unit.",
        endpoint.path
    );
    object["description"] = json!(description);
    match example {
        Some(example) => object["example"] = example,
        None => {
            object.as_object_mut().expect("an object").remove("example");
        }
    }
    exactly_one(
        object,
        &[
            Branch {
                title: "One joint state",
                present: &state,
                absent: &["samples"],
            },
            Branch {
                title: "A batch (`samples`)",
                present: &["samples"],
                absent: &state,
            },
        ],
    )
}

/// `object` (a request schema) as `oneOf` its branches: each the whole object, requiring its
/// `present` fields (not `null`) and allowing its `absent` ones only as `null`, so that no
/// request matches two branches and one with both or neither matches none. Each branch is
/// complete (not an `allOf` of the object and a rule), so that generators and readers see one
/// plain object per shape.
fn exactly_one(object: Value, branches: &[Branch]) -> Value {
    let mut top = json!({});
    for key in ["description", "example"] {
        if let Some(value) = object.get(key) {
            top[key] = value.clone();
        }
    }
    let one_of: Vec<Value> = branches
        .iter()
        .map(|branch| {
            let mut schema = object.clone();
            let fields = schema.as_object_mut().expect("a request schema is an object");
            fields.remove("description");
            fields.remove("example");
            fields.insert("title".into(), json!(branch.title));
            let mut required: Vec<Value> = fields
                .get("required")
                .and_then(Value::as_array)
                .cloned()
                .unwrap_or_default();
            let properties = fields
                .get_mut("properties")
                .and_then(Value::as_object_mut)
                .expect("a request schema has properties");
            for &name in branch.present {
                let property = properties.get_mut(name).unwrap_or_else(|| panic!("no property {name}"));
                *property = non_null(property);
                if !required.contains(&json!(name)) {
                    required.push(json!(name));
                }
            }
            let with = branch
                .present
                .iter()
                .map(|f| format!("`{f}`"))
                .collect::<Vec<_>>()
                .join(", ");
            for &name in branch.absent {
                let property = properties.get_mut(name).unwrap_or_else(|| panic!("no property {name}"));
                *property =
                    json!({"type": "null", "description": format!("Not with {with}: leave it out (or `null`).")});
            }
            fields.insert("required".into(), Value::Array(required));
            schema
        })
        .collect();
    top["oneOf"] = Value::Array(one_of);
    top
}

/// A property's schema without its `null` alternative.
fn non_null(property: &Value) -> Value {
    let mut property = property.clone();
    if let Some(branches) = property.get("oneOf").and_then(Value::as_array) {
        let kept: Vec<&Value> = branches
            .iter()
            .filter(|b| b.get("type") != Some(&json!("null")))
            .collect();
        if let [only] = kept.as_slice() {
            let mut only = (*only).clone();
            for (key, value) in property.as_object().into_iter().flatten() {
                if key != "oneOf" && only.get(key).is_none() {
                    only[key] = value.clone();
                }
            }
            return only;
        }
    }
    if let Some(types) = property.get("type").and_then(Value::as_array) {
        let kept: Vec<Value> = types.iter().filter(|t| *t != "null").cloned().collect();
        property["type"] = match kept.as_slice() {
            [only] => only.clone(),
            _ => Value::Array(kept),
        };
    }
    property
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Building the document runs every hand-written schema through utoipa's types, checking
    /// (in debug builds) that each survives unchanged.
    #[test]
    fn the_document_builds_with_every_rule() {
        let doc = serde_json::to_value(document()).unwrap();
        let schemas = &doc["components"]["schemas"];
        for name in [
            "FkRequest",
            "IkRequest",
            "GradeRequest",
            "GravityRequest",
            "ForwardDynamicsRequest",
        ] {
            assert_eq!(schemas[name]["oneOf"].as_array().map(Vec::len), Some(2), "{name}");
        }
        assert!(schemas["DynamicsRequest"].is_null());
        assert_eq!(
            doc["paths"]["/nle"]["post"]["requestBody"]["content"]["application/json"]["schema"]["$ref"],
            "#/components/schemas/NonlinearEffectsRequest"
        );
    }

    #[test]
    fn non_null_drops_the_null_alternative() {
        assert_eq!(
            non_null(&json!({"oneOf": [{"type": "null"}, {"$ref": "#/x", "description": "d"}]})),
            json!({"$ref": "#/x", "description": "d"})
        );
        assert_eq!(
            non_null(&json!({"type": ["array", "null"], "items": {}})),
            json!({"type": "array", "items": {}})
        );
    }
}
