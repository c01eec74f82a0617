// The shapes the dashboard reads from the server, in one place. The REST shapes are the
// server's own OpenAPI components (frontend/types/openapi.d.ts, generated from /openapi.json by
// openapi-typescript and checked by tests/frontend/test_api_contract.py); tsc --checkJs checks
// every view against them, the live WebSocket's messages and a live session's status included.

export {};

/**
 * @typedef {import("../types/openapi").components["schemas"]} Schemas
 * @typedef {Schemas["Board"]} Board
 * @typedef {Schemas["Recording"]} Recording
 * @typedef {Schemas["Dump"]} Dump
 * @typedef {Schemas["Job"]} Job
 * @typedef {Schemas["Series"]} Series
 * @typedef {Schemas["UploadResult"]} UploadResult
 * @typedef {Schemas["ErrorResponse"]} ErrorResponse
 * @typedef {Schemas["SessionInfo"]} ViewerSession
 * @typedef {Schemas["PortInfo"]} PortInfo
 * @typedef {Schemas["BurstInfo"]} BurstInfo
 * @typedef {Schemas["BurstSamples"]} BurstSamples
 * @typedef {Schemas["Highlight"]} Highlight
 * @typedef {Schemas["EventOut"]} Event
 * @typedef {Schemas["Me"]} Me
 * @typedef {Schemas["Fleet"]} Fleet
 * @typedef {Schemas["Member"]} Member
 * @typedef {Schemas["Token"]} Token
 * @typedef {Schemas["NewToken"]} NewToken
 * @typedef {Schemas["Share"]} Share
 * @typedef {Schemas["NewShare"]} NewShare
 * @typedef {Schemas["AuditEntry"]} AuditEntry
 * @typedef {Schemas["Trip"]} Trip
 * @typedef {Schemas["EventOut"]} TripEvent
 */

/**
 * A dump's parse report (`Dump.parse_report`, backend/intake.py parse_report: the flash
 * parser's DamageReport plus the segments).
 * @typedef {object} ParseReport
 * @property {number} [pages_total]
 * @property {number} [pages_valid]
 * @property {number} [pages_erased]
 * @property {number} [pages_corrupt]
 * @property {number} [pages_torn]
 * @property {number} [pages_duplicate]
 * @property {number} [records_salvaged]
 * @property {number} [records_dropped]
 * @property {{after_tick: number, missing_records: number}[]} [gaps]
 * @property {boolean} [wrapped]
 * @property {string[]} [warnings]
 * @property {object[]} [segments]
 * @property {number} [n_segments]
 */

/**
 * What an upload salvaged (`UploadResult.salvage`, backend/intake.py salvage_summary): the
 * losses in sentences (a truncated image, a cut segment, pages and records lost).
 * @typedef {object} Salvage
 * @property {boolean} complete
 * @property {string[]} lost
 * @property {string[]} warnings
 */

/**
 * A recording's damage report (`Recording.damage`): a dump's report, or a live run's.
 * @typedef {object} Damage
 * @property {number} [records_dropped]
 * @property {{after_tick: number, missing_records: number, reason?: string, at_t_s?: number}[]} [gaps]
 *
 * `Recording.summary`
 * @typedef {object} Summary
 * @property {number} [distance_m]
 * @property {number} [max_speed_mps]
 */

/**
 * The live path's shapes: backend/live/messages.py's Pydantic models, in /openapi.json too.
 * @typedef {Schemas["FlashStatus"]} FlashProgress
 * @typedef {Schemas["LiveStatus"]} LiveStatus
 * @typedef {Schemas["LiveRow"]} LiveRow
 * @typedef {Schemas["SessionsMessage"] | Schemas["StatusMessage"] | Schemas["SamplesMessage"]
 *   | Schemas["FlashMessage"] | Schemas["ClosedMessage"]} LiveMessage
 */
