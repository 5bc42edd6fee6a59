// The dashboard's only way to the service: its public JSON API.

/** An error answered by the service as an RFC 9457 problem document. */
export class ProblemError extends Error {
  constructor(problem, status) {
    super(problem.detail || problem.title || `HTTP ${status}`);
    this.problem = problem;
    this.status = status;
  }
}

async function request(method, path, body, contentType = 'application/json') {
  const init = { method, headers: {} };
  if (body !== undefined) {
    init.headers['content-type'] = contentType;
    init.body = contentType === 'application/json' ? JSON.stringify(body) : body;
  }
  const response = await fetch(path, init);
  const type = response.headers.get('content-type') || '';
  const data = type.includes('json') ? await response.json() : await response.text();
  if (!response.ok) {
    throw new ProblemError(typeof data === 'object' ? data : { detail: String(data) }, response.status);
  }
  return data;
}

export const listRobots = () => request('GET', '/robots?limit=1000').then((r) => r.robots);
export const getRobot = (id) => request('GET', `/robots/${encodeURIComponent(id)}`);
export const uploadUrdf = (text) => request('POST', '/robots', text, 'application/xml');
export const forward = (body) => request('POST', '/fk', body);
export const inverse = (body) => request('POST', '/ik', body);
export const gravity = (body) => request('POST', '/gravity', body);
