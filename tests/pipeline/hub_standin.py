"""A local stand-in for the Hugging Face Hub's HTTP API, for tests without a network.

It serves, from memory, the requests huggingface_hub 1.x makes for what siamgrasp and
LeRobot call: create_repo, create/delete_branch, create/delete_tag, list_repo_refs,
upload_folder (preupload, then NDJSON commits of base64 files), repo_info, list_repo_tree,
hf_hub_download and snapshot_download (HEAD and GET of `resolve` URLs). Commits are
snapshots of the whole tree; refs are branches and tags naming commits, as on the Hub.

What it does not have (a real Hub's): authentication, private repos, LFS and Xet storage
(every file is a regular blob), rate limits, the dataset viewer. `refuse(operation)` makes
one such request fail with 403, which is how the tests stop a push midway.
"""

import base64
import hashlib
import http.server
import json
import re
import threading
import urllib.parse
from dataclasses import dataclass, field

GITATTRIBUTES = b"*.parquet filter=lfs diff=lfs merge=lfs -text\n"  # what the Hub starts with


def git_blob_oid(data: bytes) -> str:
    """The git blob id the Hub reports for a regular file (what huggingface_hub compares)."""
    return hashlib.sha1(b"blob %d\0" % len(data) + data).hexdigest()


@dataclass
class Repo:
    commits: dict[str, dict[str, bytes]] = field(default_factory=dict)  # oid -> tree
    branches: dict[str, str] = field(default_factory=dict)
    tags: dict[str, str] = field(default_factory=dict)

    def resolve(self, revision: str) -> str | None:
        if revision in self.branches:
            return self.branches[revision]
        if revision in self.tags:
            return self.tags[revision]
        return revision if revision in self.commits else None

    def commit(self, parent: str | None, tree: dict[str, bytes]) -> str:
        h = hashlib.sha1(f"{parent}:{len(self.commits)}".encode())
        for path in sorted(tree):
            h.update(path.encode() + b"\0" + git_blob_oid(tree[path]).encode())
        oid = h.hexdigest()
        self.commits[oid] = tree
        return oid


class HubError(Exception):
    def __init__(self, status: int, message: str, code: str | None = None) -> None:
        super().__init__(message)
        self.status, self.code = status, code


_API = re.compile(r"^/api/datasets/(?P<repo>[^/]+/[^/]+)(?:/(?P<op>[a-z-]+)(?:/(?P<rest>.*))?)?$")
_RESOLVE = re.compile(r"^/datasets/(?P<repo>[^/]+/[^/]+)/resolve/(?P<rev>[^/]+)/(?P<path>.+)$")


class HubStandin:
    """The stand-in's state and its HTTP server (`start()` returns the endpoint URL)."""

    def __init__(self) -> None:
        self.repos: dict[str, Repo] = {}
        self.lock = threading.Lock()
        self.refused: dict[str, int] = {}
        self.calls: list[tuple[str, str]] = []  # (method, operation) of every request
        self.server: http.server.ThreadingHTTPServer | None = None
        self.endpoint = ""

    # ---- control -------------------------------------------------------------------------

    def start(self) -> str:
        standin = self

        class Handler(http.server.BaseHTTPRequestHandler):
            def log_message(self, *args) -> None:  # quiet
                pass

            def do_GET(self) -> None:
                standin._handle(self, "GET")

            def do_HEAD(self) -> None:
                standin._handle(self, "HEAD")

            def do_POST(self) -> None:
                standin._handle(self, "POST")

            def do_DELETE(self) -> None:
                standin._handle(self, "DELETE")

        self.server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        threading.Thread(target=self.server.serve_forever, daemon=True).start()
        self.endpoint = f"http://127.0.0.1:{self.server.server_address[1]}"
        return self.endpoint

    def stop(self) -> None:
        if self.server is not None:
            self.server.shutdown()
            self.server.server_close()

    def refuse(self, operation: str, skip: int = 0) -> None:
        """Answer one POST of `operation` ("commit", "tag", ...) with 403: the next one after
        `skip` more have passed."""
        self.refused[operation] = skip + 1

    def count(self, operation: str, method: str = "POST") -> int:
        return sum(1 for m, op in self.calls if (m, op) == (method, operation))

    # ---- dispatch ------------------------------------------------------------------------

    def _handle(self, request: http.server.BaseHTTPRequestHandler, method: str) -> None:
        url = urllib.parse.urlsplit(request.path)
        path = urllib.parse.unquote(url.path)
        length = int(request.headers.get("Content-Length") or 0)
        body = request.rfile.read(length) if length else b""
        try:
            with self.lock:
                status, headers, payload = self._route(method, path, body)
        except HubError as error:
            headers = {"X-Error-Message": str(error)}
            if error.code:
                headers["X-Error-Code"] = error.code
            status, payload = error.status, json.dumps({"error": str(error)}).encode()
        request.send_response(status)
        headers.setdefault("Content-Type", "application/json")
        headers["Content-Length"] = str(len(payload))
        for key, value in headers.items():
            request.send_header(key, value)
        request.end_headers()
        if method != "HEAD":
            request.wfile.write(payload)

    def _route(self, method: str, path: str, body: bytes) -> tuple[int, dict, bytes]:
        if path == "/api/repos/create":
            return self._create_repo(json.loads(body))
        if path == "/api/validate-yaml":
            return _json({"errors": [], "warnings": []})
        if match := _RESOLVE.match(path):
            self.calls.append((method, "resolve"))
            return self._file(match["repo"], match["rev"], match["path"])
        match = _API.match(path)
        if not match:
            raise HubError(404, f"no route {method} {path}")
        op = match["op"] or "info"
        self.calls.append((method, op))
        if method == "POST" and self.refused.get(op):
            self.refused[op] -= 1
            if not self.refused[op]:
                raise HubError(403, f"refused {op} (a fault the test asked for)")
        repo = self._repo(match["repo"])
        handler = getattr(self, f"_{method.lower()}_{op.replace('-', '_')}", None)
        if handler is None:
            raise HubError(404, f"no route {method} {path}")
        return handler(repo, match["repo"], match["rest"] or "", body)

    def _repo(self, repo_id: str) -> Repo:
        if repo_id not in self.repos:
            raise HubError(404, f"Repository {repo_id} not found", "RepoNotFound")
        return self.repos[repo_id]

    @staticmethod
    def _commit_of(repo: Repo, revision: str) -> str:
        oid = repo.resolve(revision)
        if oid is None:
            raise HubError(404, f"Invalid rev id: {revision}", "RevisionNotFound")
        return oid

    # ---- operations ----------------------------------------------------------------------

    def _create_repo(self, payload: dict) -> tuple[int, dict, bytes]:
        repo_id = f"{payload['organization']}/{payload['name']}"
        url = {"url": f"{self.endpoint}/datasets/{repo_id}", "name": repo_id}
        if repo_id in self.repos:
            return 409, {}, json.dumps({"error": "You already created this repo", **url}).encode()
        repo = Repo()
        repo.branches["main"] = repo.commit(None, {".gitattributes": GITATTRIBUTES})
        self.repos[repo_id] = repo
        return _json(url)

    def _get_refs(self, repo: Repo, repo_id: str, rest: str, body: bytes):
        def refs(kind: str, names: dict[str, str]) -> list[dict]:
            return [
                {"name": n, "ref": f"refs/{kind}/{n}", "targetCommit": oid}
                for n, oid in sorted(names.items())
            ]

        return _json(
            {
                "branches": refs("heads", repo.branches),
                "tags": refs("tags", repo.tags),
                "converts": [],
            }
        )

    def _post_branch(self, repo: Repo, repo_id: str, rest: str, body: bytes):
        if rest in repo.branches:
            raise HubError(409, f"Reference already exists: refs/heads/{rest}")
        start = (json.loads(body) if body else {}).get("startingPoint") or "main"
        repo.branches[rest] = self._commit_of(repo, start)
        return _json({})

    def _delete_branch(self, repo: Repo, repo_id: str, rest: str, body: bytes):
        if repo.branches.pop(rest, None) is None:
            raise HubError(404, f"Invalid rev id: {rest}", "RevisionNotFound")
        return _json({})

    def _post_tag(self, repo: Repo, repo_id: str, rest: str, body: bytes):
        tag = json.loads(body)["tag"]
        if tag in repo.tags:
            raise HubError(409, f"Tag already exists: {tag}")
        repo.tags[tag] = self._commit_of(repo, rest)
        return _json({})

    def _delete_tag(self, repo: Repo, repo_id: str, rest: str, body: bytes):
        if repo.tags.pop(rest, None) is None:
            raise HubError(404, f"Invalid rev id: {rest}", "RevisionNotFound")
        return _json({})

    def _post_preupload(self, repo: Repo, repo_id: str, rest: str, body: bytes):
        tree = repo.commits[self._commit_of(repo, rest)]
        files = [
            {
                "path": f["path"],
                "uploadMode": "regular",
                "shouldIgnore": False,
                "oid": git_blob_oid(tree[f["path"]]) if f["path"] in tree else None,
            }
            for f in json.loads(body)["files"]
        ]
        return _json({"files": files, "commitOid": repo.resolve(rest)})

    def _post_commit(self, repo: Repo, repo_id: str, rest: str, body: bytes):
        if rest not in repo.branches:
            raise HubError(404, f"Invalid rev id: {rest}", "RevisionNotFound")
        tree = dict(repo.commits[repo.branches[rest]])
        for line in body.splitlines():
            item = json.loads(line)
            key, value = item["key"], item["value"]
            if key == "file":
                tree[value["path"]] = base64.b64decode(value["content"])
            elif key == "deletedFile":
                tree.pop(value["path"], None)
            elif key == "deletedFolder":
                prefix = value["path"].rstrip("/") + "/"
                tree = {p: d for p, d in tree.items() if not p.startswith(prefix)}
            elif key != "header":
                raise HubError(400, f"the stand-in takes regular files only, got {key}")
        oid = repo.commit(repo.branches[rest], tree)
        repo.branches[rest] = oid
        url = f"{self.endpoint}/datasets/{repo_id}/commit/{oid}"
        return _json({"commitUrl": url, "commitOid": oid, "success": True})

    def _get_info(self, repo: Repo, repo_id: str, rest: str, body: bytes):
        return self._get_revision(repo, repo_id, "main", body)

    def _get_revision(self, repo: Repo, repo_id: str, rest: str, body: bytes):
        oid = self._commit_of(repo, rest)
        siblings = [{"rfilename": p} for p in sorted(repo.commits[oid])]
        return _json({"id": repo_id, "sha": oid, "siblings": siblings, "private": False})

    def _get_tree(self, repo: Repo, repo_id: str, rest: str, body: bytes):
        revision, _, prefix = rest.partition("/")
        tree = repo.commits[self._commit_of(repo, revision)]
        entries = [
            {"type": "file", "oid": git_blob_oid(data), "size": len(data), "path": p}
            for p, data in sorted(tree.items())
            if not prefix or p.startswith(prefix.rstrip("/") + "/")
        ]
        return _json(entries)

    def _file(self, repo_id: str, revision: str, path: str) -> tuple[int, dict, bytes]:
        repo = self._repo(repo_id)
        oid = self._commit_of(repo, revision)
        tree = repo.commits[oid]
        if path not in tree:
            raise HubError(404, f"Entry not found: {path}", "EntryNotFound")
        data = tree[path]
        headers = {"X-Repo-Commit": oid, "ETag": f'"{git_blob_oid(data)}"'}
        headers["Content-Type"] = "application/octet-stream"
        return 200, headers, data


def _json(value: object) -> tuple[int, dict, bytes]:
    return 200, {}, json.dumps(value).encode()
