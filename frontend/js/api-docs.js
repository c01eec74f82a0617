// Starts Swagger UI on the API docs page (/docs, backend/api/docs.py): a script file of ours,
// not the inline script FastAPI's page uses, so the page runs under the Content-Security-Policy.
/* global SwaggerUIBundle */

const root = /** @type {HTMLElement} */ (document.getElementById("swagger-ui"));
// @ts-ignore: SwaggerUIBundle is the global of /docs/assets/swagger-ui-bundle.js
SwaggerUIBundle({
  url: root.dataset.openapiUrl,
  dom_id: "#swagger-ui",
  deepLinking: true,
  layout: "BaseLayout",
  // no validator badge: it would send the schema to an outside service
  validatorUrl: null,
});
