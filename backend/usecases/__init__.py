"""What a user of mrec does, one module per kind of thing they do it to.

Every use case is a function `use_case(app, actor, ...)`: `app` is the running
application (backend/application.py, or anything with the attributes of
`backend.usecases.context.App`), `actor` who asks (backend.permissions.Actor). Each one
first asks `app.permissions.require(actor, action, resource)`, then does its work through
`app.store` (the protocols of backend/store/interface.py), and raises
`backend.errors.ServiceError`s that the API answers with their status and the CLI with
an exit code. The routers (backend/api/), the CLI (backend/commands/), the worker, the
live path and the demo all call these functions; none of them touches the store itself.

| module | what a user does |
|---|---|
| dumps | accept a dump (upload, file, bytes), list and inspect dumps, their raw bytes and jobs, reprocess or delete one |
| boards | list boards, read one, edit its name and notes |
| calibrations | install a calibration (validate, version, reprocess), read a board's calibrations |
| recordings | list and read recordings, their series, track and exports |
| jobs | list and read jobs, follow their progress |
| fusion | a worker claims a job, fuses its dump and writes the results |
| flash | download a board's flash into the store (live session and `mrec ingest --serial`) |
| live | list ports, open and close live sessions, stream, watch |
| live_recordings | store a live session as a recording |
| viewer | open, move and close a 3D view of a recording |
| service | the service's health |
| accounts | sign in and out, users, fleets and members, API tokens, share links, the audit log |
"""
