//! The robot API over HTTP (docs/robot-api.yaml), in front of the reference executor. Every
//! answer, errors included, is JSON; every call needs the bearer token.

use std::future::Future;

use axum::Router;
use axum::body::Bytes;
use axum::extract::rejection::BytesRejection;
use axum::extract::{DefaultBodyLimit, Path, Request, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use cairn_core::robot::executor::{AbortError, Executor, PlanRecord, SubmitError, Submitted};
use serde_json::{Value, json};
use sha2::{Digest, Sha256};

/// The largest envelope accepted: plans are a few kilobytes.
pub const BODY_LIMIT: usize = 1 << 20;
/// Idempotency keys: 1 to 200 visible ASCII characters.
pub const KEY_LIMIT: usize = 200;

#[derive(Clone)]
struct App {
    executor: Executor,
    /// SHA-256 of the token, so that the comparison does not leak its length or prefix.
    token_sha: [u8; 32],
}

/// The status document of a plan (`PlanStatus` in the API).
pub fn status_json(r: &PlanRecord) -> Value {
    json!({
        "id": r.id,
        "status": r.status.name(),
        "steps_done": r.steps_done,
        "steps": r.steps,
        "scene": r.envelope.scene.name,
        "operator": r.envelope.operator,
        "plan_sha256": r.envelope.plan_sha256,
        "submitted_at": r.submitted_at,
        "updated_at": r.updated_at,
        "message": r.message,
        "progress": r.progress,
    })
}

fn error(status: StatusCode, code: &str, message: impl Into<String>) -> Response {
    error_with(status, code, message, json!({}))
}

fn error_with(
    status: StatusCode,
    code: &str,
    message: impl Into<String>,
    extra: Value,
) -> Response {
    let mut body = json!({"error": code, "message": message.into()});
    if let (Some(b), Some(e)) = (body.as_object_mut(), extra.as_object()) {
        b.extend(e.clone());
    }
    (status, axum::Json(body)).into_response()
}

fn digest(token: &[u8]) -> [u8; 32] {
    Sha256::digest(token).into()
}

async fn authenticate(State(app): State<App>, request: Request, next: Next) -> Response {
    let given = request
        .headers()
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "));
    match given {
        Some(t) if digest(t.as_bytes()) == app.token_sha => next.run(request).await,
        other => {
            let message = if other.is_some() {
                "wrong bearer token"
            } else {
                "missing `Authorization: Bearer TOKEN` header"
            };
            let mut r = error(StatusCode::UNAUTHORIZED, "unauthorized", message);
            r.headers_mut()
                .insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
            r
        }
    }
}

/// The API's routes over `executor`, guarded by `token`.
pub fn router(executor: Executor, token: &str) -> Router {
    let app = App {
        executor,
        token_sha: digest(token.as_bytes()),
    };
    Router::new()
        .route("/v1/health", get(health))
        .route("/v1/plans", post(submit))
        .route("/v1/plans/{id}", get(status))
        .route("/v1/plans/{id}/abort", post(abort))
        .fallback(not_found)
        .method_not_allowed_fallback(method_not_allowed)
        .layer(middleware::from_fn_with_state(app.clone(), authenticate))
        .layer(DefaultBodyLimit::max(BODY_LIMIT))
        .with_state(app)
}

/// Serves until `shutdown` completes.
pub fn serve(
    listener: tokio::net::TcpListener,
    executor: Executor,
    token: &str,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> impl Future<Output = std::io::Result<()>> + Send + 'static {
    let app = router(executor, token);
    async move {
        axum::serve(listener, app)
            .with_graceful_shutdown(shutdown)
            .await
    }
}

/// Counts and faults. The executor's state lock is held only for memory reads, never across
/// disk I/O, so this (and `status`) answers on tokio's worker threads without blocking them.
async fn health(State(app): State<App>) -> Response {
    let h = app.executor.health();
    axum::Json(json!({
        "status": if h.is_ok() { "ok" } else { "degraded" },
        "plans": h.plans,
        "accepted": h.accepted,
        "running": h.running,
        "worker_restarts": h.worker_restarts,
        "last_fault": h.last_fault,
        "storage_error": h.storage_error,
    }))
    .into_response()
}

async fn submit(
    State(app): State<App>,
    headers: HeaderMap,
    body: Result<Bytes, BytesRejection>,
) -> Response {
    let key = match headers.get("idempotency-key").map(|v| v.to_str()) {
        None => {
            return error(
                StatusCode::BAD_REQUEST,
                "missing_idempotency_key",
                "an `Idempotency-Key` header is required, so that a retry cannot run a plan twice",
            );
        }
        Some(Ok(k))
            if !k.is_empty() && k.len() <= KEY_LIMIT && k.bytes().all(|b| b.is_ascii_graphic()) =>
        {
            k.to_string()
        }
        Some(_) => {
            return error(
                StatusCode::BAD_REQUEST,
                "bad_idempotency_key",
                format!("the `Idempotency-Key` must be 1 to {KEY_LIMIT} visible ASCII characters"),
            );
        }
    };
    let is_json = headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.split(';').next())
        .is_some_and(|v| v.trim().eq_ignore_ascii_case("application/json"));
    if !is_json {
        return error(
            StatusCode::UNSUPPORTED_MEDIA_TYPE,
            "unsupported_media_type",
            "send the envelope as `Content-Type: application/json`",
        );
    }
    let body = match body {
        Ok(b) => b,
        Err(e) if e.status() == StatusCode::PAYLOAD_TOO_LARGE => {
            return error(
                StatusCode::PAYLOAD_TOO_LARGE,
                "too_large",
                format!("an envelope is at most {BODY_LIMIT} bytes"),
            );
        }
        Err(e) => return error(StatusCode::BAD_REQUEST, "unreadable_body", e.body_text()),
    };
    let executor = app.executor.clone();
    let outcome = tokio::task::spawn_blocking(move || executor.submit(&key, &body)).await;
    match outcome {
        Ok(Ok(Submitted::Created(r))) => {
            let mut response = (StatusCode::CREATED, axum::Json(status_json(&r))).into_response();
            if let Ok(v) = HeaderValue::from_str(&format!("/v1/plans/{}", r.id)) {
                response.headers_mut().insert(header::LOCATION, v);
            }
            response
        }
        Ok(Ok(Submitted::Replayed(r))) => {
            (StatusCode::OK, axum::Json(status_json(&r))).into_response()
        }
        Ok(Err(SubmitError::Envelope(e))) => {
            let status = if e.code() == "malformed_json" || e.code() == "invalid_envelope" {
                StatusCode::BAD_REQUEST
            } else {
                StatusCode::UNPROCESSABLE_ENTITY
            };
            error_with(status, e.code(), e.to_string(), json!({"field": e.field()}))
        }
        Ok(Err(SubmitError::KeyReused { existing_id })) => error_with(
            StatusCode::CONFLICT,
            "idempotency_key_reused",
            format!("this idempotency key was used for a different envelope (plan {existing_id})"),
            json!({"plan_id": existing_id}),
        ),
        Ok(Err(SubmitError::Store(e))) => error(
            StatusCode::INTERNAL_SERVER_ERROR,
            "storage",
            format!("cannot record the plan: {e}"),
        ),
        Err(e) => error(StatusCode::INTERNAL_SERVER_ERROR, "internal", e.to_string()),
    }
}

async fn status(State(app): State<App>, Path(id): Path<String>) -> Response {
    match app.executor.get(&id) {
        Some(r) => axum::Json(status_json(&r)).into_response(),
        None => error(StatusCode::NOT_FOUND, "not_found", format!("no plan {id}")),
    }
}

async fn abort(State(app): State<App>, Path(id): Path<String>) -> Response {
    let executor = app.executor.clone();
    match tokio::task::spawn_blocking(move || executor.abort(&id)).await {
        Ok(Ok(r)) => axum::Json(status_json(&r)).into_response(),
        Ok(Err(e @ AbortError::NotFound(_))) => {
            error(StatusCode::NOT_FOUND, "not_found", e.to_string())
        }
        Ok(Err(e @ AbortError::Finished { .. })) => {
            error(StatusCode::CONFLICT, "already_finished", e.to_string())
        }
        Ok(Err(e @ AbortError::Store { .. })) => {
            error(StatusCode::INTERNAL_SERVER_ERROR, "storage", e.to_string())
        }
        Err(e) => error(StatusCode::INTERNAL_SERVER_ERROR, "internal", e.to_string()),
    }
}

async fn not_found() -> Response {
    error(StatusCode::NOT_FOUND, "not_found", "no such endpoint")
}

async fn method_not_allowed() -> Response {
    error(
        StatusCode::METHOD_NOT_ALLOWED,
        "method_not_allowed",
        "this endpoint does not take that method",
    )
}
