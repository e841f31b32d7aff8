openapi: 3.1.0
info:
  title: quadid
  version: 0.1.0
  description: |
    Parrot AR.Drone flight logs in, identified models out. Every log, model and job is kept in
    the database (SQLite, or PostgreSQL shared by several instances). Lists come a page at a
    time: `limit` (default 100, at most 1000) and `cursor`, the `next` of the previous page. Reads are open; when the server has QUADID_TOKEN set, every write (POST, PATCH,
    DELETE) needs `Authorization: Bearer TOKEN`. Every error has the body
    `{"error": {"code": "...", "message": "..."}}`; a request that fails stores nothing.
    Tables of numbers (log data, simulations, Bode data, step responses, comparisons) come as
    JSON, or as CSV with `Accept: text/csv`.
servers:
  - url: http://127.0.0.1:8080
security:
  - {}
  - bearer: []

paths:
  /healthz:
    get:
      operationId: healthz
      summary: "The process is up (liveness): answered without touching the database."
      security: []
      responses:
        "200":
          description: Healthy.
          content:
            application/json:
              schema:
                type: object
                required: [status, version, compute]
                properties:
                  status: { type: string, const: ok }
                  version: { type: string }
                  compute:
                    type: object
                    description: "the compute workers (fits, parsing, long computations): how many, and how many are running work now"
                    required: [workers, busy]
                    properties:
                      workers: { type: integer, minimum: 1 }
                      busy: { type: integer, minimum: 0 }
        "500": { $ref: "#/components/responses/Internal" }
        "403": { $ref: "#/components/responses/Forbidden" }

  /readyz:
    get:
      operationId: readyz
      summary: "The database answers too (readiness): 503 database_unavailable when it does not within 2 s."
      security: []
      responses:
        "200":
          description: Ready.
          content:
            application/json:
              schema:
                type: object
                required: [status]
                properties:
                  status: { type: string, const: ready }
        "503": { $ref: "#/components/responses/Unavailable" }
        "500": { $ref: "#/components/responses/Internal" }
        "403": { $ref: "#/components/responses/Forbidden" }

  /api/openapi.json:
    get:
      operationId: get_openapi
      summary: This document, as JSON.
      security: []
      responses:
        "200":
          description: The OpenAPI document.
          content:
            application/json:
              schema: { type: object }
        "403": { $ref: "#/components/responses/Forbidden" }

  /api/logs:
    post:
      operationId: create_log
      summary: Upload a flight log (CSV or MAT v5).
      description: |
        Either `multipart/form-data` with the file in the field `file` and the metadata as text
        fields, or the raw file as the body with the metadata in the query string. The same
        bytes uploaded again give back the stored log (200), not a copy.
      parameters:
        - { $ref: "#/components/parameters/UploadName" }
        - { $ref: "#/components/parameters/UploadDrone" }
        - { $ref: "#/components/parameters/UploadKp" }
        - { $ref: "#/components/parameters/UploadNotes" }
        - { $ref: "#/components/parameters/UploadTime" }
        - { $ref: "#/components/parameters/UploadColumns" }
        - { $ref: "#/components/parameters/UploadReference" }
      requestBody:
        required: true
        content:
          multipart/form-data:
            schema:
              type: object
              required: [file]
              properties:
                file: { type: string, format: binary }
                name: { type: string }
                drone: { type: string }
                kp: { anyOf: [{ type: number }, { type: string, maxLength: 0 }], description: "blank: not recorded" }
                notes: { type: string }
                time: { type: string, description: "CSV time column (default t)" }
                columns: { type: string, description: "role=column,... or a JSON object" }
                reference: { type: string, description: "value@time,..." }
          text/csv:
            schema: { type: string }
          application/octet-stream:
            schema: { type: string, format: binary }
          application/x-matlab-data:
            schema: { type: string, format: binary }
      responses:
        "201":
          description: Stored.
          headers:
            Location: { schema: { type: string } }
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Log" }
        "200":
          description: These bytes were stored before; the stored log.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Log" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "413": { $ref: "#/components/responses/TooLarge" }
        "415": { $ref: "#/components/responses/UnsupportedMediaType" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "408": { $ref: "#/components/responses/RequestTimeout" }
        "503": { $ref: "#/components/responses/Unavailable" }
    get:
      operationId: list_logs
      summary: The stored logs, oldest first, a page at a time.
      parameters:
        - name: drone
          in: query
          schema: { type: string }
        - { $ref: "#/components/parameters/Limit" }
        - { $ref: "#/components/parameters/Cursor" }
      responses:
        "200":
          description: One page of logs (without their bytes).
          content:
            application/json:
              schema:
                type: object
                required: [logs, next]
                properties:
                  logs:
                    type: array
                    items: { $ref: "#/components/schemas/Log" }
                  next: { $ref: "#/components/schemas/Next" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "403": { $ref: "#/components/responses/Forbidden" }

  /api/logs/{id}:
    parameters:
      - { $ref: "#/components/parameters/Id" }
    get:
      operationId: get_log
      summary: One log's record.
      responses:
        "200":
          description: The log.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Log" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "404": { $ref: "#/components/responses/NotFound" }
        "403": { $ref: "#/components/responses/Forbidden" }
    delete:
      operationId: delete_log
      summary: Delete a log. Models fitted on it keep its name and sha256.
      responses:
        "204": { description: Deleted. }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "403": { $ref: "#/components/responses/Forbidden" }

  /api/logs/{id}/data:
    parameters:
      - { $ref: "#/components/parameters/Id" }
    get:
      operationId: get_log_data
      summary: A log's samples.
      parameters:
        - name: columns
          in: query
          description: Comma-separated signal columns (default all).
          schema: { type: string }
        - name: window
          in: query
          description: START,END in seconds (blank for all).
          schema: { type: string }
      responses:
        "200":
          description: Time and the columns asked for.
          content:
            application/json:
              schema:
                type: object
                properties:
                  log_id: { type: integer }
                  time_column: { type: string }
                  time: { $ref: "#/components/schemas/Numbers" }
                  columns:
                    type: object
                    additionalProperties: { $ref: "#/components/schemas/Numbers" }
            text/csv:
              schema: { type: string }
        "400": { $ref: "#/components/responses/BadRequest" }
        "404": { $ref: "#/components/responses/NotFound" }
        "403": { $ref: "#/components/responses/Forbidden" }

  /api/fits/height:
    post:
      operationId: create_height_fit
      summary: Fit the closed height loop to height-step logs (quadid fit height).
      requestBody: { $ref: "#/components/requestBodies/HeightFit" }
      responses: &fit_responses
        "201":
          description: "The fit ran (converged or not: see each model's status) and is stored."
          content:
            application/json:
              schema:
                type: object
                properties:
                  models:
                    type: array
                    items: { $ref: "#/components/schemas/Model" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "202":
          description: |
            With `"async": true`: the fit is queued as a job, run by a worker of any instance;
            `Location` is the job, to poll.
          headers:
            Location: { schema: { type: string }, description: "/api/jobs/{id}" }
          content:
            application/json:
              schema:
                type: object
                required: [job]
                properties:
                  job: { $ref: "#/components/schemas/Job" }
        "409": { $ref: "#/components/responses/Conflict" }
        "413": { $ref: "#/components/responses/TooLarge" }
        "415": { $ref: "#/components/responses/UnsupportedMediaType" }
        "422": { $ref: "#/components/responses/Unprocessable" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "408": { $ref: "#/components/responses/RequestTimeout" }
        "503": { $ref: "#/components/responses/Unavailable" }

  /api/fits/pitch-sine:
    post:
      operationId: create_pitch_sine_fit
      summary: Fit the pitch model to sinusoid experiments (quadid fit pitch-sine).
      requestBody: { $ref: "#/components/requestBodies/PitchSineFit" }
      responses: *fit_responses

  /api/fits/pitch-table:
    post:
      operationId: create_pitch_table_fit
      summary: Fit the pitch model to a frequency table (quadid fit pitch-table).
      description: |
        The table is inline (`table: {points: [{w, ref_amp, meas_amp, phase?}]}`), inline CSV
        (`table_csv`) or a stored log holding the table's CSV (`log_id`).
      requestBody: { $ref: "#/components/requestBodies/PitchTableFit" }
      responses: *fit_responses

  /api/fits/pitch-time:
    post:
      operationId: create_pitch_time_fit
      summary: Fit 2 poles, 1 zero and a delay to pitch time responses (quadid fit pitch-time).
      requestBody: { $ref: "#/components/requestBodies/PitchTimeFit" }
      responses: *fit_responses

  /api/fits/tf:
    post:
      operationId: create_tf_fit
      summary: Fit a transfer function of given order (quadid fit tf).
      requestBody: { $ref: "#/components/requestBodies/TfFit" }
      responses: *fit_responses

  /api/jobs:
    get:
      operationId: list_jobs
      summary: Fit jobs, oldest first, a page at a time.
      parameters:
        - { name: status, in: query, schema: { type: string, enum: [queued, running, done, failed] } }
        - { $ref: "#/components/parameters/Limit" }
        - { $ref: "#/components/parameters/Cursor" }
      responses:
        "200":
          description: One page of jobs.
          content:
            application/json:
              schema:
                type: object
                required: [jobs, next]
                properties:
                  jobs:
                    type: array
                    items: { $ref: "#/components/schemas/Job" }
                  next: { $ref: "#/components/schemas/Next" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "403": { $ref: "#/components/responses/Forbidden" }

  /api/jobs/{id}:
    parameters:
      - { $ref: "#/components/parameters/Id" }
    get:
      operationId: get_job
      summary: A fit job and where it stands; model_ids when done, the error when failed.
      responses:
        "200":
          description: The job.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Job" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "404": { $ref: "#/components/responses/NotFound" }

  /api/models:
    get:
      operationId: list_models
      summary: Stored models, oldest first, a page at a time.
      parameters:
        - { name: kind, in: query, schema: { type: string }, description: "height, tf, theory-height, ..." }
        - { name: log, in: query, schema: { type: integer, format: int64 }, description: "fitted on this log" }
        - { name: drone, in: query, schema: { type: string } }
        - { name: tag, in: query, schema: { type: string }, description: "only the models with this tag" }
        - { $ref: "#/components/parameters/Limit" }
        - { $ref: "#/components/parameters/Cursor" }
        - { $ref: "#/components/parameters/Include" }
      responses:
        "200":
          description: One page of models.
          content:
            application/json:
              schema:
                type: object
                required: [models, next]
                properties:
                  models:
                    type: array
                    items: { $ref: "#/components/schemas/Model" }
                  next: { $ref: "#/components/schemas/Next" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "403": { $ref: "#/components/responses/Forbidden" }

  /api/models/theory:
    post:
      operationId: create_theory_model
      summary: A model from physical parameters, built with the model core.
      requestBody:
        required: true
        content:
          application/json:
            schema: { $ref: "#/components/schemas/TheoryRequest" }
      responses:
        "201":
          description: Stored.
          headers:
            Location: { schema: { type: string } }
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Model" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "413": { $ref: "#/components/responses/TooLarge" }
        "415": { $ref: "#/components/responses/UnsupportedMediaType" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "408": { $ref: "#/components/responses/RequestTimeout" }

  /api/models/{id}:
    parameters:
      - { $ref: "#/components/parameters/Id" }
    get:
      operationId: get_model
      summary: One model with its provenance.
      parameters:
        - { $ref: "#/components/parameters/Include" }
      responses:
        "200":
          description: The model.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Model" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "404": { $ref: "#/components/responses/NotFound" }
        "403": { $ref: "#/components/responses/Forbidden" }
    patch:
      operationId: update_model
      summary: Rename a model, change its notes, or set its tags.
      requestBody:
        required: true
        content:
          application/json:
            schema:
              type: object
              additionalProperties: false
              properties:
                name: { type: [string, "null"], pattern: "\\S", description: "not blank; null leaves it" }
                notes: { type: [string, "null"], description: "null leaves them" }
                tags: { type: [array, "null"], maxItems: 16, items: { type: string, minLength: 1, maxLength: 40, pattern: "\\S" }, description: "replaces the tags (trimmed, sorted, repeats dropped; no control characters); null leaves them" }
      responses:
        "200":
          description: The changed model.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Model" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "415": { $ref: "#/components/responses/UnsupportedMediaType" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "408": { $ref: "#/components/responses/RequestTimeout" }
        "413": { $ref: "#/components/responses/TooLarge" }
    delete:
      operationId: delete_model
      summary: Delete a model.
      responses:
        "204": { description: Deleted. }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "403": { $ref: "#/components/responses/Forbidden" }

  /api/models/{id}/simulate:
    parameters:
      - { $ref: "#/components/parameters/Id" }
    post:
      operationId: simulate_model
      summary: The model's response to a step, pulse, sinusoid, input series or a log's input.
      description: |
        With a log's input the answer also holds the log's output and the fit %
        100·(1 − ‖y − ŷ‖/‖y − mean(y)‖), the model started at rest at the first sample's levels
        (ŷ = y₀ + G·(u − u₀)). The columns default to the log's mapping (`input`, `output`),
        the input to its reference schedule.
      requestBody:
        required: true
        content:
          application/json:
            schema: { $ref: "#/components/schemas/SimulateRequest" }
      responses:
        "200":
          description: The simulation.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Simulation" }
            text/csv:
              schema: { type: string, description: "time,input,output[,measured]" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "413": { $ref: "#/components/responses/TooLarge" }
        "415": { $ref: "#/components/responses/UnsupportedMediaType" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "408": { $ref: "#/components/responses/RequestTimeout" }
        "503": { $ref: "#/components/responses/Unavailable" }

  /api/models/{id}/validate:
    parameters:
      - { $ref: "#/components/parameters/Id" }
    post:
      operationId: validate_model
      summary: The model judged on other logs, as MATLAB's compare and resid in one report.
      description: |
        For each log: the segment used (found as the fit would: a height model takes the clean
        step the segment finder keeps at the log's kp, from 1 s before it), the simulated fit %,
        the autocorrelation of the residuals (the prediction errors through the fit's noise
        model) over 25 lags with its 99 % band and the Ljung–Box verdict, the cross-correlation
        of the prewhitened input with the residuals over ±25 lags with its band and Haugh's
        verdict, and `pass`. A height loop model runs at each log's own kp (the request's `kp`,
        else the log's metadata, else the model's). A model whose fit % is 0 or below fails.
      requestBody:
        required: true
        content:
          application/json:
            schema: { $ref: "#/components/schemas/ValidateRequest" }
      responses:
        "200":
          description: The validation on each log.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/ValidationReport" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "413": { $ref: "#/components/responses/TooLarge" }
        "415": { $ref: "#/components/responses/UnsupportedMediaType" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "408": { $ref: "#/components/responses/RequestTimeout" }
        "503": { $ref: "#/components/responses/Unavailable" }

  /api/models/{id}/plan:
    parameters:
      - { $ref: "#/components/parameters/Id" }
    post:
      operationId: plan_model
      summary: The experiments that would shrink a model's intervals most (height flights, pitch sinusoids).
      description: |
        A height loop model: for each gain, the largest step the limits allow (kp·|Δh| under
        0.95·vz_max, |Δh| at most max_step_m), its predicted 95 % intervals of m, kd and T after
        it (from the Fisher information of the sampled loop's response combined with the
        model's covariance), and a schedule ready to fly; best first by the predicted mass
        half-width. A pitch-sine model: for each candidate frequency below 0.8 of Nyquist, the
        largest amplitude inside the attitude limit, the predicted 95 % intervals of k, a, ωn,
        ζ (and T) after one more sinusoid test (the Fisher information of the model's own points
        and the new one, each weighted by its ratio noise), and the sampled sinusoid to fly;
        best first by the geometric mean of the predicted half-widths over the present ones.
        The body takes the options of the model's kind (height: kps, max_step_m, vz_max,
        level_m, duration_s; pitch: frequencies, max_angle_rad, duration_s).
      requestBody:
        required: true
        content:
          application/json:
            schema: { $ref: "#/components/schemas/PlanRequest" }
      responses:
        "200":
          description: The plan.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Plan" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "413": { $ref: "#/components/responses/TooLarge" }
        "415": { $ref: "#/components/responses/UnsupportedMediaType" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "408": { $ref: "#/components/responses/RequestTimeout" }
        "503": { $ref: "#/components/responses/Unavailable" }

  /api/models/{id}/bode:
    parameters:
      - { $ref: "#/components/parameters/Id" }
    get:
      operationId: get_bode
      summary: Magnitude and phase over frequency.
      parameters:
        - { name: w, in: query, schema: { type: string }, description: "comma-separated rad/s, each finite and >= 0; at most 100 000" }
        - { name: w_min, in: query, schema: { type: number, exclusiveMinimum: 0, default: 0.01 }, description: "below w_max" }
        - { name: w_max, in: query, schema: { type: number, exclusiveMinimum: 0, default: 100 }, description: "above w_min" }
        - { name: n, in: query, schema: { type: integer, minimum: 2, maximum: 100000, default: 200 } }
        - { name: ci, in: query, schema: { type: number, minimum: 50, maximum: 99.9 }, description: "a confidence level (%): the response's simultaneous band beside it, from the parameters' confidence region (sampled; at most 20 000 points; models whose fit kept parameter correlations)" }
      responses:
        "200":
          description: The frequency response.
          content:
            application/json:
              schema:
                type: object
                required: [model_id, omega, magnitude, magnitude_db, phase, phase_deg]
                properties:
                  model_id: { type: integer }
                  omega: { $ref: "#/components/schemas/Numbers" }
                  magnitude: { $ref: "#/components/schemas/Numbers" }
                  magnitude_db: { $ref: "#/components/schemas/Numbers" }
                  phase: { $ref: "#/components/schemas/Numbers" }
                  phase_deg: { $ref: "#/components/schemas/Numbers" }
                  magnitude_lower: { $ref: "#/components/schemas/Numbers" }
                  magnitude_upper: { $ref: "#/components/schemas/Numbers" }
                  phase_lower: { $ref: "#/components/schemas/Numbers" }
                  phase_upper: { $ref: "#/components/schemas/Numbers" }
                  ci: { $ref: "#/components/schemas/BandInfo" }
            text/csv:
              schema: { type: string }
        "400": { $ref: "#/components/responses/BadRequest" }
        "404": { $ref: "#/components/responses/NotFound" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "503": { $ref: "#/components/responses/Unavailable" }

  /api/models/{id}/poles:
    parameters:
      - { $ref: "#/components/parameters/Id" }
    get:
      operationId: get_poles
      summary: Poles, zeros, damping, DC gain.
      responses:
        "200":
          description: The model's roots.
          content:
            application/json:
              schema:
                type: object
                properties:
                  model_id: { type: integer }
                  poles: { $ref: "#/components/schemas/ComplexList" }
                  zeros: { $ref: "#/components/schemas/ComplexList" }
                  damping:
                    type: array
                    items:
                      type: object
                      properties:
                        pole: { type: array, items: { type: number } }
                        wn: { type: number }
                        zeta: { type: number }
                  dc_gain: { type: [number, "null"] }
                  delay: { type: number }
                  stable: { type: boolean }
        "400": { $ref: "#/components/responses/BadRequest" }
        "404": { $ref: "#/components/responses/NotFound" }
        "403": { $ref: "#/components/responses/Forbidden" }

  /api/models/{id}/step:
    parameters:
      - { $ref: "#/components/parameters/Id" }
    get:
      operationId: get_step
      summary: The unit step response and its metrics.
      parameters:
        - { name: t_end, in: query, schema: { type: number, minimum: 1.0e-6 }, description: "s; default: 7 time constants of the slowest pole; t_end/dt at most 100 000" }
        - { name: dt, in: query, schema: { type: number, exclusiveMinimum: 0 }, description: "s; default t_end/1000" }
        - { name: ci, in: query, schema: { type: number, minimum: 50, maximum: 99.9 }, description: "a confidence level (%): the response's simultaneous band beside it, from the parameters' confidence region (sampled; at most 20 000 points; models whose fit kept parameter correlations)" }
      responses:
        "200":
          description: The step response.
          content:
            application/json:
              schema:
                type: object
                properties:
                  model_id: { type: integer }
                  time: { $ref: "#/components/schemas/Numbers" }
                  input: { $ref: "#/components/schemas/Numbers" }
                  output: { $ref: "#/components/schemas/Numbers" }
                  info: { type: [object, "null"] }
                  lower: { $ref: "#/components/schemas/Numbers" }
                  upper: { $ref: "#/components/schemas/Numbers" }
                  ci: { $ref: "#/components/schemas/BandInfo" }
            text/csv:
              schema: { type: string }
        "400": { $ref: "#/components/responses/BadRequest" }
        "404": { $ref: "#/components/responses/NotFound" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "503": { $ref: "#/components/responses/Unavailable" }

  /api/compare:
    post:
      operationId: compare_models
      summary: Several models on one log's input, each with its fit % on the log's output.
      requestBody:
        required: true
        content:
          application/json:
            schema:
              type: object
              required: [log_id, model_ids]
              additionalProperties: false
              properties:
                log_id: { $ref: "#/components/schemas/Id" }
                model_ids: { type: array, items: { $ref: "#/components/schemas/Id" }, minItems: 1, maxItems: 32, uniqueItems: true }
                input: { type: string }
                output: { type: string }
                window: { type: array, items: { type: number }, minItems: 2, maxItems: 2 }
      responses:
        "200":
          description: The comparison.
          content:
            application/json:
              schema:
                type: object
                properties:
                  log_id: { type: integer }
                  input: { type: string }
                  output: { type: string }
                  time: { $ref: "#/components/schemas/Numbers" }
                  measured: { $ref: "#/components/schemas/Numbers" }
                  models:
                    type: array
                    items:
                      type: object
                      properties:
                        model_id: { type: integer }
                        name: { type: string }
                        kind: { type: string }
                        output: { $ref: "#/components/schemas/Numbers" }
                        fit_percent: { type: [number, "null"], description: "null when the measurement is constant" }
                  parameters:
                    type: array
                    description: "every parameter any model has (rest levels left out), one value per model in their order, null where a model has none"
                    items:
                      type: object
                      required: [name, values, disjoint, changed]
                      properties:
                        name: { type: string }
                        values:
                          type: array
                          items:
                            oneOf:
                              - type: "null"
                              - type: object
                                required: [value, ci95]
                                properties:
                                  value: { type: [number, "null"] }
                                  ci95: { oneOf: [{ type: "null" }, { type: array, items: { type: [number, "null"] }, minItems: 2, maxItems: 2 }] }
                        disjoint: { type: array, items: { type: array, items: { type: integer }, minItems: 2, maxItems: 2 }, description: "pairs of model ids whose 95 % intervals do not overlap" }
                        changed: { type: boolean }
                  step_metrics:
                    type: array
                    items:
                      type: object
                      required: [model_id, rise_time, settling_time, overshoot_percent]
                      properties:
                        model_id: { type: integer }
                        rise_time: { type: [number, "null"] }
                        settling_time: { type: [number, "null"], description: "2 % band" }
                        overshoot_percent: { type: [number, "null"] }
            text/csv:
              schema: { type: string, description: "time,measured,model_ID,..." }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "415": { $ref: "#/components/responses/UnsupportedMediaType" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "408": { $ref: "#/components/responses/RequestTimeout" }
        "413": { $ref: "#/components/responses/TooLarge" }
        "503": { $ref: "#/components/responses/Unavailable" }

  # The dashboard: HTML pages for browsers, over the same store. Reads are open; the pages'
  # forms write through the API above with the token the user types.
  /api/drones/{drone}/validation:
    parameters:
      - { name: drone, in: path, required: true, schema: { type: string } }
    get:
      operationId: drone_validation
      summary: Every stored model of a drone judged on every log of it (a cross-validation matrix).
      description: |
        Each cell is `POST /api/models/{id}/validate` of one model on one log, at the log's own
        kp and reference (its metadata): the fit %, the two tests' verdicts and `pass`, or the
        error that kept the model from running there. At most the newest 20 models and 20
        logs (`limited` says when there were more).
      responses:
        "200":
          description: The matrix.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/CrossValidation" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "408": { $ref: "#/components/responses/RequestTimeout" }
        "503": { $ref: "#/components/responses/Unavailable" }

  /:
    get:
      operationId: dashboard_index
      summary: "Dashboard: the stored models (filtered) and logs, with the upload, fit and compare forms."
      parameters:
        - { name: kind, in: query, schema: { type: string }, description: "only models of this kind (blank: any)" }
        - { name: log, in: query, schema: { anyOf: [{ type: integer, format: int64 }, { type: string, maxLength: 0 }] }, description: "only models fitted on this log (blank: any, as the filter form sends it)" }
        - { name: drone, in: query, schema: { type: string }, description: "only models of this drone (blank: any)" }
        - { name: tag, in: query, schema: { type: string }, description: "only models with this tag (blank: any)" }
      responses:
        "200": &html_page
          description: An HTML page.
          content:
            text/html:
              schema: { type: string }
        "400": { $ref: "#/components/responses/BadRequest" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "503": { $ref: "#/components/responses/Unavailable" }

  /models/{id}:
    parameters:
      - { $ref: "#/components/parameters/Id" }
    get:
      operationId: dashboard_model
      summary: "Dashboard: one model's parameters with 95 % intervals, its figures (measured and simulated, Bode, pole-zero map, root locus) and the theory beside it."
      responses:
        "200": *html_page
        "400": { $ref: "#/components/responses/BadRequest" }
        "404": { $ref: "#/components/responses/NotFound" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "503": { $ref: "#/components/responses/Unavailable" }

  /models/{id}/download.json:
    parameters:
      - { $ref: "#/components/parameters/Id" }
    get:
      operationId: download_model_json
      summary: The model as GET /api/models/{id} gives it, as a file.
      responses:
        "200":
          description: A JSON file (Content-Disposition attachment).
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Model" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "404": { $ref: "#/components/responses/NotFound" }
        "403": { $ref: "#/components/responses/Forbidden" }

  /models/{id}/download.m:
    parameters:
      - { $ref: "#/components/parameters/Id" }
    get:
      operationId: download_model_matlab
      summary: "A MATLAB script: G = tf(num, den, 'InputDelay', T), with the model's provenance as comments."
      responses:
        "200": &script_file
          description: A text file (Content-Disposition attachment).
          content:
            text/plain:
              schema: { type: string }
        "400": { $ref: "#/components/responses/BadRequest" }
        "404": { $ref: "#/components/responses/NotFound" }
        "403": { $ref: "#/components/responses/Forbidden" }

  /models/{id}/download.py:
    parameters:
      - { $ref: "#/components/parameters/Id" }
    get:
      operationId: download_model_python
      summary: "A python-control script: G = ct.tf(num, den), a delay as a 5th-order ct.pade in series."
      responses:
        "200": *script_file
        "400": { $ref: "#/components/responses/BadRequest" }
        "404": { $ref: "#/components/responses/NotFound" }
        "403": { $ref: "#/components/responses/Forbidden" }

  /compare:
    get:
      operationId: dashboard_compare
      summary: "Dashboard: several models simulated on one log's input on one plot, each with its fit %."
      description: |
        The columns and window default to those the first model was fitted on when it came
        from this log, then to the log's column mapping, then to h_ref/h or theta_ref/theta.
      parameters:
        - { name: log, in: query, required: true, schema: { $ref: "#/components/schemas/Id" } }
        - name: models
          in: query
          required: true
          description: "model ids, comma-separated (models=1,2) or repeated (models=1&models=2); at most 32, none repeated"
          schema: { type: string }
        - { name: input, in: query, schema: { type: string } }
        - { name: output, in: query, schema: { type: string } }
        - { name: window, in: query, schema: { type: string }, description: "START,END in seconds" }
        - { name: changed, in: query, schema: { type: string }, description: "1 or true: the parameter table keeps only the rows where two models' intervals do not overlap" }
      responses:
        "200": *html_page
        "400": { $ref: "#/components/responses/BadRequest" }
        "404": { $ref: "#/components/responses/NotFound" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "503": { $ref: "#/components/responses/Unavailable" }

  /drones/{drone}/validation:
    parameters:
      - { name: drone, in: path, required: true, schema: { type: string } }
    get:
      operationId: dashboard_drone_validation
      summary: "Dashboard: the drone's cross-validation matrix, a table coloured by verdict."
      responses:
        "200": *html_page
        "400": { $ref: "#/components/responses/BadRequest" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "503": { $ref: "#/components/responses/Unavailable" }

  /assets/dashboard.js:
    get:
      operationId: dashboard_script
      summary: The dashboard's script (embedded in the binary).
      security: []
      responses:
        "200":
          description: JavaScript.
          content:
            text/javascript:
              schema: { type: string }
        "403": { $ref: "#/components/responses/Forbidden" }

  /assets/dashboard.css:
    get:
      operationId: dashboard_style
      summary: The dashboard's style sheet (embedded in the binary).
      security: []
      responses:
        "200":
          description: CSS.
          content:
            text/css:
              schema: { type: string }
        "403": { $ref: "#/components/responses/Forbidden" }

components:
  securitySchemes:
    bearer:
      type: http
      scheme: bearer

  parameters:
    Include:
      name: include
      in: query
      description: "the long arrays of the model's result to show (left out otherwise, and named in `omitted`): simulation (the simulated output on each window), readings (how each sine point was read); comma-separated"
      schema: { type: string, pattern: "^((simulation|readings)(,(simulation|readings))*)?$" }
    Id:
      name: id
      in: path
      required: true
      schema: { $ref: "#/components/schemas/Id" }
    Limit: { name: limit, in: query, schema: { type: integer, minimum: 1, maximum: 1000, default: 100 }, description: "rows in a page" }
    Cursor: { name: cursor, in: query, schema: { type: string }, description: "the next of the previous page" }
    UploadName: { name: name, in: query, schema: { type: string }, description: "raw bodies: the log's name" }
    UploadDrone: { name: drone, in: query, schema: { type: string } }
    UploadKp: { name: kp, in: query, schema: { anyOf: [{ type: number }, { type: string, maxLength: 0 }] }, description: "the height gain flown (blank: not recorded, as the upload form sends it)" }
    UploadNotes: { name: notes, in: query, schema: { type: string } }
    UploadTime: { name: time, in: query, schema: { type: string, default: t }, description: "CSV time column" }
    UploadColumns: { name: columns, in: query, schema: { type: string }, description: "role=column,... e.g. input=h_ref,output=h" }
    UploadReference: { name: reference, in: query, schema: { type: string }, description: "reference schedule value@time,..." }

  requestBodies:
    HeightFit:
      required: true
      content:
        application/json:
          schema: { $ref: "#/components/schemas/HeightFitRequest" }
    TfFit:
      required: true
      content:
        application/json:
          schema: { $ref: "#/components/schemas/TfFitRequest" }
    PitchSineFit:
      required: true
      content:
        application/json:
          schema: { $ref: "#/components/schemas/PitchSineFitRequest" }
    PitchTimeFit:
      required: true
      content:
        application/json:
          schema: { $ref: "#/components/schemas/PitchTimeFitRequest" }
    PitchTableFit:
      required: true
      content:
        application/json:
          schema: { $ref: "#/components/schemas/PitchTableFitRequest" }

  responses:
    BadRequest:
      description: Malformed or invalid input; the message says what and where.
      content:
        application/json:
          schema: { $ref: "#/components/schemas/Error" }
    Unauthorized:
      description: A write without the server's bearer token.
      content:
        application/json:
          schema: { $ref: "#/components/schemas/Error" }
    NotFound:
      description: No such id.
      content:
        application/json:
          schema: { $ref: "#/components/schemas/Error" }
    Conflict:
      description: A source log was deleted while the model was built.
      content:
        application/json:
          schema: { $ref: "#/components/schemas/Error" }
    TooLarge:
      description: The body is over the server's limit (16 MiB by default).
      content:
        application/json:
          schema: { $ref: "#/components/schemas/Error" }
    UnsupportedMediaType:
      description: A content type the route does not take.
      content:
        application/json:
          schema: { $ref: "#/components/schemas/Error" }
    Unprocessable:
      description: The data cannot give the fit asked for (too few samples, no experiment found).
      content:
        application/json:
          schema: { $ref: "#/components/schemas/Error" }
    Forbidden:
      description: "A Host the server does not answer to (host_not_allowed; QUADID_ALLOWED_HOSTS), or a write from another origin's page (cross_origin)."
      content:
        application/json:
          schema: { $ref: "#/components/schemas/Error" }
    RequestTimeout:
      description: The body did not arrive within the server's body timeout (QUADID_BODY_TIMEOUT).
      content:
        application/json:
          schema: { $ref: "#/components/schemas/Error" }
    Unavailable:
      description: "The computation did not finish within the server's limit (compute_timeout; QUADID_COMPUTE_TIMEOUT), the server is at its connection limit, or (readyz) the database does not answer. Nothing was stored; try again after Retry-After seconds."
      headers:
        Retry-After: { schema: { type: integer } }
      content:
        application/json:
          schema: { $ref: "#/components/schemas/Error" }
    Internal:
      description: A server fault; the details are in the server log only.
      content:
        application/json:
          schema: { $ref: "#/components/schemas/Error" }

  schemas:
    Next:
      description: The cursor of the next page, or null on the last.
      oneOf: [{ type: string }, { type: "null" }]

    Job:
      type: object
      required: [id, kind, status, attempts, created_at, updated_at]
      properties:
        id: { type: integer }
        kind: { type: string, enum: [height, pitch-sine, pitch-table, pitch-time, tf] }
        status: { type: string, enum: [queued, running, done, failed] }
        attempts: { type: integer, description: "times a worker started it (at most 3)" }
        model_ids: { type: array, items: { type: integer }, description: "when done" }
        error:
          description: "when failed: what the synchronous route would have answered"
          type: object
          required: [code, message]
          properties:
            code: { type: string }
            message: { type: string }
        created_at: { type: string }
        updated_at: { type: string }

    Error:
      type: object
      required: [error]
      properties:
        error:
          type: object
          required: [code, message]
          properties:
            code: { type: string, examples: [ragged_row, unknown_column, not_found] }
            message: { type: string }

    Id:
      type: integer
      format: int64
      minimum: 1
      maximum: 9223372036854775807

    Numbers:
      type: array
      description: "null where a value is not finite (an infinite gain at a pole on the imaginary axis, an unstable response)"
      items: { type: [number, "null"] }

    Window:
      type: array
      description: "[START, END] in seconds, START < END"
      items: { type: number }
      minItems: 2
      maxItems: 2

    ComplexList:
      type: array
      items: { type: array, items: { type: number }, minItems: 2, maxItems: 2, description: "[re, im]" }

    Log:
      type: object
      properties:
        id: { type: integer }
        name: { type: string }
        sha256: { type: string }
        format: { type: string, enum: [csv, mat] }
        size: { type: integer, description: bytes }
        time_column: { type: string }
        columns: { type: array, items: { type: string }, description: "signal columns; MAT ones are VARIABLE:INDEX" }
        samples: { type: integer }
        sample_time: { type: number, description: "median step, s" }
        duration: { type: number, description: s }
        drone: { type: [string, "null"] }
        kp: { type: [number, "null"] }
        notes: { type: [string, "null"] }
        mapping: { type: object, additionalProperties: { type: string } }
        reference: { type: [string, "null"] }
        created_at: { type: string, format: date-time }

    TransferFunction:
      type: object
      properties:
        num: { $ref: "#/components/schemas/Numbers" }
        den: { $ref: "#/components/schemas/Numbers" }
        delay: { type: number, description: s }

    Model:
      type: object
      properties:
        id: { type: integer }
        kind: { type: string, examples: [height, pitch-sine, pitch-table, pitch-time, tf, theory-height, theory-pitch] }
        name: { type: string }
        notes: { type: [string, "null"] }
        method: { type: string }
        drone: { type: [string, "null"] }
        tf: { $ref: "#/components/schemas/TransferFunction" }
        matlab: { type: string }
        fit_percent: { type: [number, "null"] }
        status: { type: [string, "null"], description: "converged, iteration_limit, no_progress, time_limit (the fit time limit ran out first: the best estimate so far) or failed: REASON; null for theory models" }
        result: { description: "the fit report (without its long arrays unless ?include= asks for them: see omitted), or the theory's derived quantities. Each of its params is {name, value, std_error, ci95: [low, high]}, and scale: log where the 95 % interval is value·exp(±t·std_error/value) (the mass), absent where it is value ± t·std_error" }
        settings: { type: object, description: "the options the model was built with" }
        window: { description: "the data windows used" }
        sources:
          type: array
          items:
            type: object
            properties:
              log_id: { type: [integer, "null"], description: "null once the log is deleted" }
              name: { type: string }
              sha256: { type: string }
        tags: { type: array, items: { type: string }, description: "sorted" }
        quadid_version: { type: string }
        created_at: { type: string, format: date-time }
        omitted: { type: array, items: { type: string, enum: [simulation, readings] }, description: "the result's long arrays left out of this representation; GET /api/models/{id}?include= and GET /api/models?include= show them" }

    Delay:
      description: "estimate, none, or a fixed delay in seconds"
      oneOf:
        - { type: string, enum: [estimate, none] }
        - { type: number, minimum: 0 }

    HeightFitRequest:
      type: object
      description: |
        `quadid fit height`'s options under the same names, plus the data (log_id and/or
        log_ids) and the stored model's name and notes. Options left out come from the logs'
        metadata (column mapping, reference, kp), then from the fit's defaults.
      additionalProperties: false
      properties:
        log_id: { $ref: "#/components/schemas/Id" }
        log_ids: { type: array, items: { $ref: "#/components/schemas/Id" }, maxItems: 32, uniqueItems: true, description: "with log_id, the ids together at most 32, none repeated" }
        name: { type: [string, "null"], description: "the stored model's name (default: from the kind and the logs)" }
        notes: { type: [string, "null"] }
        max_iterations: { type: integer, minimum: 0, maximum: 1000 }
        time: { type: string, minLength: 1, description: "the log's own time column; another one is refused" }
        input: { type: string, minLength: 1, description: "a column of the log (default: the log's mapping, then the fit's default)" }
        output: { type: string, minLength: 1 }
        delay: { $ref: "#/components/schemas/Delay" }
        kp:
          oneOf:
            - { type: number }
            - { type: array, items: { type: number }, minItems: 1, maxItems: 32 }
        reference: { type: string, minLength: 1, description: "schedule value@time,..." }
        window: { $ref: "#/components/schemas/Window" }
        windows: { type: array, items: { $ref: "#/components/schemas/Window" }, maxItems: 32, description: "one window per log in the logs' order, instead of window" }
        structure: { type: string, enum: [free, theory, loop, loop_lag, plant, best], default: best, description: "loop_lag: the loop with a first-order lag of the drone's speed loop; plant: the drone's dynamics fitted to the logged command (vz_ref) and speed (vz); best never chooses loop_lag, and takes plant in place of the closed-loop structures where the log records vz_ref and vz and the data bear the premise out (structure_choice says why or why not)" }
        joint: { type: boolean, default: false }
        share: { type: string, enum: [m, "m,kd", "m,delay", "m,kd,delay"], default: m, description: "with joint: what the flights share (the mass always); the rest is fitted per flight" }
        bootstrap: { type: integer, minimum: 0, maximum: 1000, default: 0, description: "refits of a parametric bootstrap that widen a single flight's loop-structure intervals to their spread (the loop flown again with the noise fed back); 0: none" }
        vz_max: { type: number, default: 1 }
        vz: { type: string, minLength: 1 }
        vz_ref: { type: string, minLength: 1 }
        async: { type: boolean, default: false, description: "queue the fit as a job: 202 and its Location" }
        each: { type: boolean, default: false, description: "fit every log of log_ids on its own (a kp list gives each its kp)" }
        segments: { type: string, enum: [longest, all], default: longest, description: "without a window: the longest clean step, or all clean steps jointly" }
        noise: { type: string, enum: [ar, white], default: ar, description: "noise model behind the intervals and the structure choice" }
        initial: { type: string, enum: [rest, estimate, auto], default: auto, description: "the state at each window's first sample: rest; estimate (the loop structures fit its height and speed, x0[e]; free and theory their model's state); auto (the loop structures estimate it where that lowers the prediction errors' AIC by more than 2, the others take rest; the result's initial_choice says which and why, and its initial is estimate where the start was fitted, absent at rest)" }
      examples:
        - { log_id: 1, kp: 1.0, delay: estimate }

    TfFitRequest:
      type: object
      description: "`quadid fit tf`'s options, the data and the stored model's name and notes."
      additionalProperties: false
      properties:
        log_id: { $ref: "#/components/schemas/Id" }
        log_ids: { type: array, items: { $ref: "#/components/schemas/Id" }, maxItems: 32, uniqueItems: true, description: "with log_id, the ids together at most 32, none repeated" }
        name: { type: [string, "null"], description: "the stored model's name (default: from the kind and the logs)" }
        notes: { type: [string, "null"] }
        max_iterations: { type: integer, minimum: 0, maximum: 1000 }
        time: { type: string, minLength: 1, description: "the log's own time column; another one is refused" }
        input: { type: string, minLength: 1, description: "a column of the log (default: the log's mapping, then the fit's default)" }
        output: { type: string, minLength: 1 }
        delay: { $ref: "#/components/schemas/Delay" }
        poles: { type: integer, minimum: 0, maximum: 8, default: 2 }
        zeros: { type: integer, minimum: 0, maximum: 8, default: 0 }
        window: { $ref: "#/components/schemas/Window" }
        reference: { type: string, minLength: 1, description: "schedule value@time,..." }
        joint: { type: boolean, default: false }
        async: { type: boolean, default: false, description: "queue the fit as a job: 202 and its Location" }
        each: { type: boolean, default: false, description: "fit every log of log_ids on its own" }
        noise: { type: string, enum: [ar, white], default: ar, description: "noise model behind the intervals" }
        initial: { type: string, enum: [rest, zero, estimate, auto], default: auto, description: "the state at the first sample, as MATLAB's InitialCondition" }
      examples:
        - { log_ids: [1], input: h_ref, output: h, poles: 2, zeros: 0 }

    PitchSineFitRequest:
      type: object
      description: "`quadid fit pitch-sine`'s options, the data and the stored model's name and notes."
      additionalProperties: false
      properties:
        log_id: { $ref: "#/components/schemas/Id" }
        log_ids: { type: array, items: { $ref: "#/components/schemas/Id" }, maxItems: 32, uniqueItems: true, description: "with log_id, the ids together at most 32, none repeated" }
        name: { type: [string, "null"], description: "the stored model's name (default: from the kind and the logs)" }
        notes: { type: [string, "null"] }
        max_iterations: { type: integer, minimum: 0, maximum: 1000 }
        time: { type: string, minLength: 1, description: "the log's own time column; another one is refused" }
        input: { type: string, minLength: 1, description: "a column of the log (default: the log's mapping, then the fit's default)" }
        output: { type: string, minLength: 1 }
        delay: { $ref: "#/components/schemas/Delay" }
        fit: { type: string, enum: [auto, magnitude, complex], default: auto }
        settle: { type: number, minimum: 0, description: "seconds of each segment skipped as transient" }
        async: { type: boolean, default: false, description: "queue the fit as a job: 202 and its Location" }
        each: { type: boolean, default: false, description: "fit every log of log_ids on its own" }

    PitchTimeFitRequest:
      type: object
      description: "`quadid fit pitch-time`'s options, the data and the stored model's name and notes."
      additionalProperties: false
      properties:
        log_id: { $ref: "#/components/schemas/Id" }
        log_ids: { type: array, items: { $ref: "#/components/schemas/Id" }, maxItems: 32, uniqueItems: true, description: "with log_id, the ids together at most 32, none repeated" }
        name: { type: [string, "null"], description: "the stored model's name (default: from the kind and the logs)" }
        notes: { type: [string, "null"] }
        max_iterations: { type: integer, minimum: 0, maximum: 1000 }
        time: { type: string, minLength: 1, description: "the log's own time column; another one is refused" }
        input: { type: string, minLength: 1, description: "a column of the log (default: the log's mapping, then the fit's default)" }
        output: { type: string, minLength: 1 }
        delay: { $ref: "#/components/schemas/Delay" }
        window: { $ref: "#/components/schemas/Window" }
        async: { type: boolean, default: false, description: "queue the fit as a job: 202 and its Location" }
        each: { type: boolean, default: false, description: "fit every log of log_ids on its own" }
        noise: { type: string, enum: [ar, white], default: ar, description: "noise model behind the intervals" }
        initial: { type: string, enum: [rest, zero, estimate, auto], default: auto, description: "the state at the first sample, as MATLAB's InitialCondition" }

    PitchTableFitRequest:
      type: object
      description: |
        Exactly one of `table` (points), `table_csv`, or `log_id` (a stored log holding the
        table's CSV), with `quadid fit pitch-table`'s options.
      additionalProperties: false
      properties:
        log_id: { $ref: "#/components/schemas/Id" }
        table:
          type: object
          required: [points]
          properties:
            name: { type: string }
            points:
              type: array
              items:
                type: object
                required: [w, ref_amp, meas_amp]
                properties:
                  w: { type: number, description: rad/s }
                  ref_amp: { type: number }
                  meas_amp: { type: number }
                  phase: { type: number, description: rad }
        table_csv: { type: string, description: "CSV with w, ref_amp, meas_amp[, phase]" }
        name: { type: [string, "null"] }
        notes: { type: [string, "null"] }
        max_iterations: { type: integer, minimum: 0, maximum: 1000 }
        delay: { $ref: "#/components/schemas/Delay" }
        fit: { type: string, enum: [auto, magnitude, complex], default: auto }
        sample_time: { type: number, exclusiveMinimum: 0, description: "s; points at or above pi/sample_time are refused" }
        sampled: { type: boolean, default: false, description: "fit the exact discrete-time (ZOH) response at sample_time" }
        async: { type: boolean, default: false, description: "queue the fit as a job: 202 and its Location" }

    TheoryRequest:
      description: "kind height (mass and gains) or pitch (eq 48's parameters), with an optional name, notes and drone."
      oneOf:
        - type: object
          required: [kind, mass, kp, kd]
          additionalProperties: false
          properties:
            kind: { const: height }
            name: { type: [string, "null"] }
            notes: { type: [string, "null"] }
            drone: { type: [string, "null"] }
            mass: { type: number, exclusiveMinimum: 0, description: kg }
            kp: { type: number, exclusiveMinimum: 0, description: "outer gain" }
            kd: { type: number, exclusiveMinimum: 0, description: "inner gain, N/(m/s)" }
            scheme: { type: string, enum: [inner-outer, pd], default: inner-outer }
        - type: object
          required: [kind, k, a, wn, zeta]
          additionalProperties: false
          properties:
            kind: { const: pitch }
            name: { type: [string, "null"] }
            notes: { type: [string, "null"] }
            drone: { type: [string, "null"] }
            k: { type: number, description: "gain of k(s + a)/(s² + 2ζωn s + ωn²)" }
            a: { type: number }
            wn: { type: number, exclusiveMinimum: 0, description: rad/s }
            zeta: { type: number }
            delay: { type: number, minimum: 0, default: 0, description: s }
      examples:
        - { kind: height, mass: 0.42, kp: 1.3, kd: 0.9 }
        - { kind: pitch, k: 1.8838, a: 2.8285, wn: 3.4057, zeta: 0.4872 }

    SimulateRequest:
      type: object
      required: [input]
      additionalProperties: false
      properties:
        t_end: { type: number, minimum: 1.0e-6, default: 10, description: "generated inputs: end of the grid, s; t_end/dt at most 100 000" }
        dt: { type: number, exclusiveMinimum: 0, description: "generated inputs: step, s (default t_end/1000)" }
        ci: { type: number, minimum: 50, maximum: 99.9, description: "a confidence level (%): the response's band beside it (lower, upper); at most 20 000 points" }
        input:
          oneOf:
            - type: object
              required: [type]
              additionalProperties: false
              properties:
                type: { const: step }
                amplitude: { type: number, default: 1 }
                start: { type: number, default: 0 }
            - type: object
              required: [type, width]
              additionalProperties: false
              properties:
                type: { const: pulse }
                amplitude: { type: number, default: 1 }
                start: { type: number, default: 0 }
                width: { type: number }
            - type: object
              required: [type, omega]
              additionalProperties: false
              properties:
                type: { const: sine }
                amplitude: { type: number, default: 1 }
                omega: { type: number, description: rad/s }
                phase: { type: number, default: 0 }
            - type: object
              required: [type, time, values]
              additionalProperties: false
              properties:
                type: { const: series }
                time: { type: array, items: { type: number }, minItems: 1, maxItems: 100000, description: "finite, increasing, s" }
                values: { type: array, items: { type: number }, minItems: 1, maxItems: 100000, description: "as many as time" }
            - type: object
              required: [type, log_id]
              additionalProperties: false
              properties:
                type: { const: log }
                log_id: { $ref: "#/components/schemas/Id" }
                input: { type: string }
                output: { type: string }
                window: { type: array, items: { type: number }, minItems: 2, maxItems: 2 }

    ValidateRequest:
      type: object
      additionalProperties: false
      description: "the logs: log_id and/or log_ids, at most 32 together, none repeated"
      properties:
        log_id: { $ref: "#/components/schemas/Id" }
        log_ids: { type: array, items: { $ref: "#/components/schemas/Id" }, maxItems: 32, uniqueItems: true }
        kp: { type: number, exclusiveMinimum: 0, description: "the gain the logs were flown with (default: each log's own, else the model's)" }
        window: { $ref: "#/components/schemas/Window" }
        input: { type: string }
        output: { type: string }
        reference: { type: string, description: "reference schedule value@time,... (default: the log's own)" }
        lags: { type: integer, minimum: 1, maximum: 200, default: 25 }

    ValidationReport:
      type: object
      required: [model_id, pass, validations]
      properties:
        model_id: { type: integer }
        pass: { type: boolean, description: "every log passes" }
        validations:
          type: array
          items: { $ref: "#/components/schemas/Validation" }

    Validation:
      type: object
      required: [log_id, log, input, output, windows, segments, samples, fit_percent, residual_rms, residuals, whiteness, cross_correlation, pass, verdict, notes, experiments]
      properties:
        log_id: { type: integer }
        log: { type: string }
        input: { type: string, description: "a column, or a reference schedule value@time,..." }
        output: { type: string }
        kp: { type: [number, "null"] }
        windows: { type: array, items: { $ref: "#/components/schemas/Window" } }
        segments: { type: array, items: { type: object } }
        samples: { type: integer }
        fit_percent: { type: [number, "null"] }
        residual_rms: { type: [number, "null"] }
        residuals: { type: string, description: "what the tests ran on" }
        whiteness:
          type: object
          required: [samples, lags, autocorr, bound_99, outside, q_statistic, dof, p_value, pass]
          properties:
            samples: { type: integer }
            lags: { type: array, items: { type: integer } }
            autocorr: { $ref: "#/components/schemas/Numbers" }
            bound_99: { type: [number, "null"] }
            outside: { type: integer }
            q_statistic: { type: [number, "null"] }
            dof: { type: integer }
            p_value: { type: [number, "null"] }
            pass: { type: boolean }
        cross_correlation:
          type: object
          required: [samples, lags, values, bound_99, outside, s_statistic, dof, p_value, pass]
          properties:
            samples: { type: integer }
            lags: { type: array, items: { type: integer } }
            values: { $ref: "#/components/schemas/Numbers" }
            bound_99: { type: [number, "null"] }
            outside: { type: integer }
            s_statistic: { type: [number, "null"] }
            dof: { type: integer }
            p_value: { type: [number, "null"] }
            pass: { type: boolean }
        pass: { type: boolean }
        verdict: { type: string }
        notes: { type: array, items: { type: string } }
        experiments:
          type: array
          items:
            type: object
            required: [window, rest_level, time, measured, simulated]
            properties:
              window: { $ref: "#/components/schemas/Window" }
              rest_level: { type: [number, "null"] }
              time: { $ref: "#/components/schemas/Numbers" }
              measured: { $ref: "#/components/schemas/Numbers" }
              simulated: { $ref: "#/components/schemas/Numbers" }

    CrossValidation:
      type: object
      required: [drone, models, logs, cells, limited]
      properties:
        drone: { type: string }
        models:
          type: array
          items:
            type: object
            required: [id, name, kind]
            properties: { id: { type: integer }, name: { type: string }, kind: { type: string } }
        logs:
          type: array
          items:
            type: object
            required: [id, name, kp]
            properties: { id: { type: integer }, name: { type: string }, kp: { type: [number, "null"] } }
        cells:
          type: array
          description: one row per model, one cell per log
          items:
            type: array
            items:
              type: object
              required: [model_id, log_id, fit_percent, whiteness, cross_correlation, pass, verdict, error]
              properties:
                model_id: { type: integer }
                log_id: { type: integer }
                fit_percent: { type: [number, "null"] }
                whiteness: { type: [boolean, "null"] }
                cross_correlation: { type: [boolean, "null"] }
                pass: { type: [boolean, "null"] }
                verdict: { type: [string, "null"] }
                error: { type: [string, "null"] }
        limited: { type: boolean }

    PlanRequest:
      type: object
      additionalProperties: false
      properties:
        kps: { type: array, items: { type: number, exclusiveMinimum: 0, maximum: 100 }, minItems: 1, maxItems: 50, default: [0.5, 1, 1.5, 2, 2.5, 3] }
        max_step_m: { type: number, exclusiveMinimum: 0, maximum: 10, default: 1 }
        vz_max: { type: number, exclusiveMinimum: 0, maximum: 10, default: 1 }
        level_m: { type: number, minimum: 0, maximum: 10, default: 1 }
        duration_s: { type: number, exclusiveMinimum: 0, maximum: 120, default: 20, description: "height: the response recorded after the step; pitch: the test's length" }
        frequencies: { type: array, items: { type: number, exclusiveMinimum: 0, maximum: 1000 }, minItems: 1, maxItems: 50, description: "pitch: candidate rad/s (default 12 from 0.5 to 20, log-spaced)" }
        max_angle_rad: { type: number, exclusiveMinimum: 0, maximum: 1, default: 0.3, description: "pitch: the attitude limit, for the reference and the predicted response" }

    Plan:
      type: object
      required: [present_ci95, experiments, method]
      properties:
        present_ci95: { type: object, additionalProperties: { type: array, items: { type: number }, minItems: 2, maxItems: 2 } }
        method: { type: string }
        experiments:
          type: array
          items:
            anyOf:
              - type: object
                description: a height flight
                required: [kp, step_m, schedule, predicted_ci95, mass_shrink]
                properties:
                  kp: { type: number }
                  step_m: { type: number }
                  schedule: { type: string, description: "the reference to fly, value@time,..." }
                  predicted_ci95: { type: object, additionalProperties: { type: array, items: { type: number }, minItems: 2, maxItems: 2 } }
                  mass_shrink: { type: number, description: "the predicted mass half-width over the present one" }
              - type: object
                description: a pitch sinusoid test
                required: [frequencies, amplitudes, schedule, predicted_ci95, shrink]
                properties:
                  frequencies: { type: array, items: { type: number }, description: "rad/s" }
                  amplitudes: { type: array, items: { type: number }, description: "reference amplitude, rad" }
                  schedule: { type: string, description: "the sampled sinusoid to fly, value@time,... (held between samples)" }
                  predicted_ci95: { type: object, additionalProperties: { type: array, items: { type: number }, minItems: 2, maxItems: 2 } }
                  shrink: { type: number, description: "the geometric mean of the predicted half-widths over the present ones" }

    BandInfo:
      type: object
      required: [level, method, failed_draws]
      properties:
        level: { type: number }
        method: { type: string }
        failed_draws: { type: integer, description: "parameter values of the region whose model was unstable or could not be built" }

    Simulation:
      type: object
      properties:
        model_id: { type: integer }
        time: { $ref: "#/components/schemas/Numbers" }
        input: { $ref: "#/components/schemas/Numbers" }
        output: { $ref: "#/components/schemas/Numbers" }
        lower: { $ref: "#/components/schemas/Numbers" }
        upper: { $ref: "#/components/schemas/Numbers" }
        ci: { $ref: "#/components/schemas/BandInfo" }
        log:
          type: object
          description: only for a log's input
          properties:
            log_id: { type: integer }
            input: { type: string }
            output: { type: [string, "null"] }
            measured: { oneOf: [{ $ref: "#/components/schemas/Numbers" }, { type: "null" }] }
            fit_percent: { type: [number, "null"] }
