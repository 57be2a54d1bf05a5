// The viewer's port: a small HTTP/1.1 server on the I/O thread. It answers GET / with the built
// viewer (clients/web, read once from config.web_root), GET /library/FILE-STEM with a library
// file's glTF so that the viewer can show the mesh, and upgrades GET /ws to a WebSocket, which
// then becomes a Connection like any TCP one. Every session has a deadline and a byte limit on
// what it reads; nothing outside the web root and the library's own files is ever read.
#include <fstream>
#include <iterator>

#include "inbetween/demo_mesh.h"
#include "inbetween/demo_rig.h"
#include "inbetween/log_escape.h"
#include "inbetween/server/metrics.h"
#include "inbetween/websocket/http.h"
#include "server_impl.h"

namespace inbetween::server {

namespace {

// A keep-alive session that sends no next request for this long is closed.
constexpr std::chrono::seconds kKeepAliveTimeout{5};
// The viewer is a few files; a web root holding more, or larger, is not the viewer.
constexpr std::size_t kMaxWebFiles = 64;
constexpr std::uintmax_t kMaxWebBytes = 64u << 20;
// The largest library file served.
constexpr std::uintmax_t kMaxLibraryFileBytes = 512u << 20;

std::string_view content_type_of(const std::filesystem::path& path) {
  const std::string ext = path.extension().string();
  if (ext == ".html") return "text/html; charset=utf-8";
  if (ext == ".js" || ext == ".mjs") return "text/javascript; charset=utf-8";
  if (ext == ".css") return "text/css; charset=utf-8";
  if (ext == ".json" || ext == ".map") return "application/json";
  if (ext == ".png") return "image/png";
  if (ext == ".svg") return "image/svg+xml";
  if (ext == ".wasm") return "application/wasm";
  if (ext == ".glb") return "model/gltf-binary";
  if (ext == ".gltf") return "model/gltf+json";
  return "application/octet-stream";
}

std::optional<std::string> read_whole_file(const std::filesystem::path& path, std::uintmax_t limit) {
  std::error_code ec;
  const std::uintmax_t size = std::filesystem::file_size(path, ec);
  if (ec || size > limit) return std::nullopt;
  std::ifstream in(path, std::ios::binary);
  if (!in) return std::nullopt;
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) return std::nullopt;
  return bytes;
}

std::string lower_ascii(std::string_view text) {
  std::string out(text);
  for (char& c : out) c = char(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

// A browser always sends Origin with a WebSocket request; a page from another site must not
// drive this server through the user's browser (the server has no authentication). Tools that
// send no Origin are not browsers and are let in, as on the TCP port.
bool same_origin(const websocket::HttpRequest& request) {
  const auto origin = request.header("origin");
  if (!origin) return true;
  const auto host = request.header("host");
  if (!host) return false;
  const std::string o = lower_ascii(*origin);
  const std::string h = lower_ascii(*host);
  return o == "http://" + h || o == "https://" + h;
}

}  // namespace

void Server::Impl::load_web_root() {
  namespace fs = std::filesystem;
  const fs::path& root = config.web_root;
  std::error_code ec;
  if (root.empty() || !fs::is_directory(root, ec)) {
    log->warn("the viewer is not built ({} is not a folder): GET / will say how to build it",
              root.empty() ? std::string("no web root") : escape_for_log(root.string()));
    return;
  }
  std::uintmax_t total = 0;
  for (const fs::directory_entry& entry : fs::directory_iterator(root, ec)) {
    // Only regular files directly in the folder: no subfolder, no symlink out of it.
    if (!entry.is_regular_file(ec) || entry.is_symlink(ec)) continue;
    const std::string name = entry.path().filename().string();
    if (web_files.size() == kMaxWebFiles) {
      log->warn("web root {}: more than {} files; the rest are not served",
                escape_for_log(root.string()), kMaxWebFiles);
      break;
    }
    std::optional<std::string> bytes = read_whole_file(entry.path(), kMaxWebBytes - total);
    if (!bytes) {
      log->warn("web root: cannot read {} (or over {} MiB in all); not served",
                escape_for_log(entry.path().string()), kMaxWebBytes >> 20);
      continue;
    }
    total += bytes->size();
    web_files.emplace(name, WebFile{std::string(content_type_of(entry.path())), std::move(*bytes)});
  }
  if (!web_files.contains("index.html")) {
    log->warn("web root {} has no index.html: GET / will say how to build the viewer",
              escape_for_log(root.string()));
  }
}

Server::Impl::HttpReply Server::Impl::reply_for_library_file(std::string_view stem) {
  const std::shared_ptr<const LibraryFile> file = library.file_by_stem(stem);
  if (stem.empty() || stem.find('/') != std::string_view::npos || stem == "." || stem == ".." ||
      file == nullptr) {
    return {404, "text/plain; charset=utf-8",
            "no library file '" + escape_for_log(stem, 80) + "' (GET /library/FILE-STEM)\n", {}};
  }
  const std::string path = file->path.string();
  if (path.starts_with("<builtin>/")) {
    if (stem != demo::kDemoAssetName) return {404, "text/plain", "a built-in asset has no file\n", {}};
    // The demo rig with its skinned body (demo_mesh.h), built once.
    const std::vector<std::uint8_t>& glb = demo::demo_glb();
    return {200, "model/gltf-binary", std::string(glb.begin(), glb.end()), {}};
  }
  const std::string ext = file->path.extension().string();
  if (ext != ".glb" && ext != ".gltf") {
    return {404, "text/plain; charset=utf-8",
            "'" + escape_for_log(stem, 80) + "' is motion capture (" + ext + "): it has no mesh\n", {}};
  }
  // Read now, not at load: the served bytes are those of the file the clips came from or newer.
  std::optional<std::string> bytes = read_whole_file(file->path, kMaxLibraryFileBytes);
  if (!bytes) return {500, "text/plain", "cannot read the library file\n", {}};
  return {200, std::string(content_type_of(file->path)), std::move(*bytes), {}};
}

Server::Impl::HttpReply Server::Impl::reply_for_probe(std::string_view path) {
  // From the snapshot, as Server::snapshot() reads it: every figure of one instant.
  ServerSnapshot s;
  {
    std::lock_guard lock(snapshot_mutex);
    s = snapshot;
  }
  if (path == "/metrics") return {200, std::string(kMetricsContentType), render_metrics(s), {}};
  if (path == "/healthz") return {200, "text/plain; charset=utf-8", "ok\n", {}};
  const Readiness ready = readiness(s);
  if (ready.ready) return {200, "text/plain; charset=utf-8", "ready\n", {}};
  return {503, "text/plain; charset=utf-8", "not ready: " + ready.reason + "\n", {}};
}

asio::awaitable<void> Server::Impl::http_accept_loop() {
  // Open through the shutdown drain, for /readyz and /metrics; close_http() ends it.
  while (http_acceptor.is_open()) {
    std::error_code ec;
    tcp::socket socket =
        co_await http_acceptor.async_accept(asio::redirect_error(asio::use_awaitable, ec));
    if (!http_acceptor.is_open()) co_return;
    if (ec) {
      log->warn("HTTP accept failed: {}", ec.message());
      asio::steady_timer pause(io, std::chrono::milliseconds(50));
      co_await pause.async_wait(asio::redirect_error(asio::use_awaitable, ec));
      continue;
    }
    const tcp::endpoint remote = socket.remote_endpoint(ec);
    const std::string address = ec ? std::string("unknown") : remote.address().to_string();
    std::size_t& mine = http_sessions_per_peer[address];
    if (http_sockets.size() >= config.max_http_sessions ||
        mine >= config.max_http_sessions_per_peer) {
      // Over the limits: a short answer, written without waiting, and the socket closed.
      ++refused_connections;
      log->warn("HTTP: refused a session from {}: {} open ({} from that address)", address,
                http_sockets.size(), mine);
      if (mine == 0) http_sessions_per_peer.erase(address);
      socket.non_blocking(true, ec);
      const std::string head = websocket::response_head(503, "text/plain", 0, false);
      socket.write_some(asio::buffer(head), ec);
      socket.close(ec);
      continue;
    }
    ++mine;
    const std::string peer = ec ? std::string("unknown peer")
                                : address + ":" + std::to_string(remote.port());
    auto shared = std::make_shared<tcp::socket>(std::move(socket));
    const std::uint64_t id = next_http_session++;
    http_sockets.emplace(id, shared);
    asio::co_spawn(io, http_session(shared, peer),
                   [this, id, address](std::exception_ptr e) {
                     http_sockets.erase(id);
                     if (auto it = http_sessions_per_peer.find(address);
                         it != http_sessions_per_peer.end() && --it->second == 0) {
                       http_sessions_per_peer.erase(it);
                     }
                     if (!e) return;
                     try {
                       std::rethrow_exception(e);
                     } catch (const std::exception& ex) {
                       log->error("HTTP session: internal error: {}", ex.what());
                     }
                   });
  }
}

asio::awaitable<void> Server::Impl::http_session(std::shared_ptr<tcp::socket> socket,
                                                 std::string peer) {
  std::error_code ec;
  std::string buffer;
  asio::steady_timer deadline(io);
  // The timer closes the socket, which ends whatever read or write is pending.
  auto arm = [&deadline, weak = std::weak_ptr<tcp::socket>(socket)](auto duration) {
    deadline.expires_after(duration);
    deadline.async_wait([weak](const std::error_code& error) {
      if (error) return;
      if (auto s = weak.lock()) {
        std::error_code ignored;
        s->close(ignored);
      }
    });
  };
  auto respond = [&](const HttpReply& reply, bool keep_alive,
                     bool head_only) -> asio::awaitable<bool> {
    const std::string head = websocket::response_head(reply.status, reply.content_type,
                                                      reply.body.size(), keep_alive, reply.headers);
    const std::array<asio::const_buffer, 2> buffers{
        asio::buffer(head), asio::buffer(reply.body.data(), head_only ? 0 : reply.body.size())};
    // A reader that takes nothing for idle_timeout is dropped, as on the TCP port.
    arm(config.idle_timeout + std::chrono::milliseconds(reply.body.size() / 1000));
    co_await asio::async_write(*socket, buffers, asio::redirect_error(asio::use_awaitable, ec));
    deadline.cancel();
    co_return !ec;
  };
  for (bool first = true; http_acceptor.is_open(); first = false) {
    if (first) {
      arm(config.handshake_timeout);
    } else {
      arm(kKeepAliveTimeout);
    }
    const std::size_t head_size = co_await asio::async_read_until(
        *socket, asio::dynamic_buffer(buffer, websocket::kMaxRequestHeadBytes), "\r\n\r\n",
        asio::redirect_error(asio::use_awaitable, ec));
    deadline.cancel();
    // (Replies are named variables, never temporaries in a co_await expression: GCC 12 can
    // destroy such a temporary twice.)
    if (ec == asio::error::not_found) {
      const HttpReply too_large{431, "text/plain", "request head over 16 KiB\n", {}};
      co_await respond(too_large, false, false);
      co_return;
    }
    if (ec) co_return;  // closed by the client, or by the deadline: nothing to answer
    const std::string head = buffer.substr(0, head_size);
    buffer.erase(0, head_size);
    Result<websocket::HttpRequest> request = websocket::parse_request(head);
    if (!request) {
      log->info("HTTP {}: bad request: {}", peer, escape_for_log(request.error().message));
      const HttpReply bad{400, "text/plain", request.error().message + "\n", {}};
      co_await respond(bad, false, false);
      co_return;
    }
    const bool head_only = request->method == "HEAD";
    const bool keep_alive = request->keep_alive();
    Result<std::string> path = request->path();
    HttpReply reply;
    if (!path) {
      reply = {404, "text/plain", path.error().message + "\n", {}};
    } else if (*path == "/ws") {
      if (stopping) {
        reply = {503, "text/plain", "the server is shutting down\n", {}};
      } else if (auto error = websocket::check_websocket_request(*request)) {
        reply = {error->status, "text/plain", error->message + "\n", {}};
        if (error->status == 426) reply.headers.push_back("Sec-WebSocket-Version: 13");
      } else if (!same_origin(*request)) {
        log->warn("HTTP {}: refused a WebSocket from the page of another site ({})", peer,
                  escape_for_log(*request->header("origin"), 100));
        reply = {403, "text/plain", "cross-origin WebSocket refused\n", {}};
      } else {
        const std::string response =
            websocket::switching_protocols_response(*request->header("sec-websocket-key"));
        arm(config.handshake_timeout);
        co_await asio::async_write(*socket, asio::buffer(response),
                                   asio::redirect_error(asio::use_awaitable, ec));
        deadline.cancel();
        if (ec || stopping || !socket->is_open()) co_return;
        log->debug("HTTP {}: WebSocket opened", peer);
        socket->set_option(tcp::no_delay(true), ec);
        if (config.socket_send_buffer_bytes > 0) {
          socket->set_option(asio::socket_base::send_buffer_size(config.socket_send_buffer_bytes), ec);
        }
        adopt_connection(std::move(*socket), Transport::kWebSocket,
                         std::vector<std::uint8_t>(buffer.begin(), buffer.end()));
        co_return;
      }
    } else if (request->method != "GET" && !head_only) {
      reply = {405, "text/plain", "only GET and HEAD\n", {"Allow: GET, HEAD"}};
    } else if (*path == "/metrics" || *path == "/readyz" || *path == "/healthz") {
      reply = reply_for_probe(*path);
    } else if (path->starts_with("/library/")) {
      reply = reply_for_library_file(std::string_view(*path).substr(9));
    } else {
      const std::string name = *path == "/" ? "index.html" : path->substr(1);
      if (auto file = web_files.find(name); file != web_files.end()) {
        reply = {200, file->second.content_type, file->second.bytes, {}};
      } else if (name == "index.html") {
        reply = {404, "text/plain; charset=utf-8",
                 "The viewer is not built. Build it with scripts/run (or the inbetween_web target: "
                 "it needs Node and clients/web's npm packages, which scripts/setup installs).\n",
                 {}};
      } else {
        reply = {404, "text/plain; charset=utf-8", "not found\n", {}};
      }
    }
    if (reply.status >= 400) {
      log->debug("HTTP {}: {} {} -> {}", peer, escape_for_log(request->method, 10),
                 escape_for_log(request->target, 120), reply.status);
    }
    const bool written = co_await respond(reply, keep_alive, head_only);
    if (!written || !keep_alive) co_return;
  }
}

}  // namespace inbetween::server
