openapi: 3.0.3
info:
  title: Cairn robot API
  version: "1"
  description: |
    How approved plans reach a robot cell. The workbench and `cairn send` submit an approved-plan
    envelope under an idempotency key; the cell checks it (schema, version, the plan's SHA-256,
    the scene's content hash, object ids) before accepting it, runs it, and reports per-step
    progress. `cairn robot-sim` is the reference implementation.

    Every call needs `Authorization: Bearer TOKEN`. Every answer, errors included, is JSON; an
    error carries a stable `error` code and a `message` for people.

    The example envelope is for the sample scene `scenes/single-box`; it is valid against a
    `cairn robot-sim` that knows that scene.

    Retrying a submission under the same `Idempotency-Key` with the same envelope returns the
    plan it made (200) and never runs it again; the same key with a different envelope is refused
    (409) with the id of the plan the key belongs to.
servers:
  - url: http://127.0.0.1:8750
security:
  - bearer: []
paths:
  /v1/health:
    get:
      operationId: health
      summary: The cell is up; how many plans it holds.
      responses:
        "200":
          description: Up.
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Health"
        "401":
          $ref: "#/components/responses/Unauthorized"
  /v1/plans:
    post:
      operationId: submitPlan
      summary: Submit an approved plan.
      parameters:
        - name: Idempotency-Key
          in: header
          required: true
          description: One key per approval; retries reuse it. 1 to 200 visible ASCII characters.
          schema:
            type: string
            minLength: 1
            maxLength: 200
            pattern: "^[!-~]+$"
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: "#/components/schemas/Envelope"
            example: {"format": "cairn-approved-plan", "version": 1, "scene": {"name": "scenes/single-box", "sha256": "a903569b23f334782b6fa2149b326fbf709dd11d8004d1b0fed2f6930c24df05"}, "operator": "Ada Lovelace", "approved_at": "2026-12-12T15:26:13Z", "plan_sha256": "468b4a6f473916c70e74136bc61d12fc91cb7b4daa6c673400c5dbc19f3964fd", "plan": {"planner": "multi-step", "scene": "scenes/single-box", "steps": [{"action": "extract", "arm": "right", "grasp": "front", "object": 1}], "target": 1, "task": "extract", "version": 1}}
      responses:
        "201":
          description: Accepted; the plan is queued.
          links:
            GetPlan:
              operationId: getPlan
              parameters:
                id: "$response.body#/id"
            AbortPlan:
              operationId: abortPlan
              parameters:
                id: "$response.body#/id"
          headers:
            Location:
              description: The plan's status URL.
              schema:
                type: string
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/PlanStatus"
        "200":
          description: A retry of an earlier submission; nothing new runs.
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/PlanStatus"
        "400":
          description: Not JSON, not an envelope (a field is missing or of the wrong type), or a missing or bad idempotency key.
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
        "401":
          $ref: "#/components/responses/Unauthorized"
        "409":
          description: The idempotency key belongs to a different envelope.
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
        "413":
          description: The envelope is larger than 1 MiB.
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
        "415":
          description: The body is not sent as application/json.
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
        "422":
          description: |
            A well-formed envelope the cell refuses: unknown version (`unsupported_version`), a plan
            that does not match its hash (`plan_hash_mismatch`), a scene the cell does not know
            (`unknown_scene`) or whose content differs (`scene_hash_mismatch`), a plan for another
            scene (`scene_mismatch`), or a plan that does not fit the scene, such as unknown
            objects (`invalid_plan`).
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
        "500":
          $ref: "#/components/responses/Storage"
  /v1/plans/{id}:
    get:
      operationId: getPlan
      summary: A plan's status and per-step progress.
      parameters:
        - $ref: "#/components/parameters/PlanId"
      responses:
        "200":
          description: The plan.
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/PlanStatus"
        "401":
          $ref: "#/components/responses/Unauthorized"
        "404":
          $ref: "#/components/responses/NotFound"
  /v1/plans/{id}/abort:
    post:
      operationId: abortPlan
      summary: Abort a plan; a running one stops after the step in progress.
      parameters:
        - $ref: "#/components/parameters/PlanId"
      responses:
        "200":
          description: Aborted (or stopping after the current step).
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/PlanStatus"
        "401":
          $ref: "#/components/responses/Unauthorized"
        "404":
          $ref: "#/components/responses/NotFound"
        "409":
          description: The plan has already finished.
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
        "500":
          $ref: "#/components/responses/Storage"
components:
  securitySchemes:
    bearer:
      type: http
      scheme: bearer
  parameters:
    PlanId:
      name: id
      in: path
      required: true
      schema:
        type: string
  responses:
    Unauthorized:
      description: The bearer token is missing or wrong.
      headers:
        WWW-Authenticate:
          schema:
            type: string
      content:
        application/json:
          schema:
            $ref: "#/components/schemas/Error"
    Storage:
      description: |
        The cell could not write the change to its state folder (`storage`: disk full, folder
        read-only), so the change did not happen: a submission is not queued, an abort is not
        made. Retry once the cell's disk is fixed; `health` reports the error meanwhile.
      content:
        application/json:
          schema:
            $ref: "#/components/schemas/Error"
    NotFound:
      description: No such plan.
      content:
        application/json:
          schema:
            $ref: "#/components/schemas/Error"
  schemas:
    Error:
      type: object
      required: [error, message]
      properties:
        error:
          type: string
          description: Stable code, such as `unauthorized` or `plan_hash_mismatch`.
        message:
          type: string
        field:
          type: string
          nullable: true
          description: The envelope field at fault, when there is one.
        plan_id:
          type: string
          description: With `idempotency_key_reused`, the plan the key belongs to.
    Health:
      type: object
      required: [status, plans, accepted, running, worker_restarts, last_fault, storage_error]
      properties:
        status:
          type: string
          enum: [ok, degraded]
          description: "`degraded` while the last write to the state folder failed."
        worker_restarts:
          type: integer
          minimum: 0
          description: Times the executor's worker failed and was started again.
        last_fault:
          type: string
          nullable: true
          description: What the worker's last failure was.
        storage_error:
          type: string
          nullable: true
          description: Why the last write to the state folder failed, until a write succeeds.
        plans:
          type: integer
          minimum: 0
        accepted:
          type: integer
          minimum: 0
        running:
          type: integer
          minimum: 0
    Envelope:
      type: object
      description: An approved plan (docs/robot-api.md).
      required: [format, version, scene, operator, approved_at, plan_sha256, plan]
      additionalProperties: false
      properties:
        format:
          type: string
          enum: [cairn-approved-plan]
        version:
          type: integer
          enum: [1]
        scene:
          type: object
          required: [name, sha256]
          additionalProperties: false
          properties:
            name:
              type: string
              minLength: 1
            sha256:
              type: string
              pattern: "^[0-9a-f]{64}$"
        operator:
          type: string
          minLength: 1
        approved_at:
          type: string
          format: date-time
        plan_sha256:
          type: string
          pattern: "^[0-9a-f]{64}$"
        plan:
          type: object
          description: A plan document (docs/plan-format.md).
    PlanStatus:
      type: object
      required: [id, status, steps_done, steps, scene, operator, plan_sha256, submitted_at, updated_at, progress]
      properties:
        id:
          type: string
        status:
          type: string
          enum: [accepted, running, succeeded, failed, aborted, interrupted]
        steps_done:
          type: integer
          minimum: 0
        steps:
          type: integer
          minimum: 0
        scene:
          type: string
        operator:
          type: string
        plan_sha256:
          type: string
        submitted_at:
          type: string
          format: date-time
        updated_at:
          type: string
          format: date-time
        message:
          type: string
          nullable: true
          description: Why a plan failed, was aborted or was interrupted.
        progress:
          type: array
          items:
            $ref: "#/components/schemas/StepProgress"
    StepProgress:
      type: object
      required: [index, action, object, arm, ok, moved, started_at, finished_at]
      properties:
        index:
          type: integer
          minimum: 0
        action:
          type: string
        object:
          type: integer
        arm:
          type: string
        ok:
          type: boolean
          description: Nothing but the handled object moved more than 5 mm.
        moved:
          type: array
          items:
            type: object
            required: [object, mm]
            properties:
              object:
                type: integer
              mm:
                type: number
        started_at:
          type: string
          format: date-time
        finished_at:
          type: string
          format: date-time
