// SPDX-License-Identifier: GPL-3.0-or-later
// The pure parts of the HTTP layer, without sockets: the request-head examination of the
// connection layer (server/src/http_server.h) and content negotiation (server/src/negotiate.h).
#include <gtest/gtest.h>

#include "http_server.h"
#include "negotiate.h"

namespace bwthumb::server {
namespace {

HeadRefusal refusal(const std::string& head, ConnectionLimits limits = {}) {
  auto r = examineHead(head, limits);
  EXPECT_TRUE(std::holds_alternative<HeadRefusal>(r)) << head.substr(0, 200);
  return std::holds_alternative<HeadRefusal>(r) ? std::get<HeadRefusal>(r) : HeadRefusal{0, "", ""};
}

RequestHead accepted(const std::string& head, ConnectionLimits limits = {}) {
  auto r = examineHead(head, limits);
  EXPECT_TRUE(std::holds_alternative<RequestHead>(r))
      << head.substr(0, 200) << " -> " << (std::holds_alternative<HeadRefusal>(r) ? std::get<HeadRefusal>(r).detail : "");
  return std::holds_alternative<RequestHead>(r) ? std::get<RequestHead>(r) : RequestHead{};
}

TEST(RequestHead, LengthEndsAtTheFirstEmptyLine) {
  EXPECT_EQ(headLength("GET / HTTP/1.1\r\nHost: a\r\n\r\nBODY"), 27u);
  EXPECT_EQ(headLength("GET / HTTP/1.1\nHost: a\n\nBODY"), 24u);
  EXPECT_EQ(headLength("GET / HTTP/1.1\r\nHost: a\r\n"), 0u);
  EXPECT_EQ(headLength(""), 0u);
}

TEST(RequestHead, FramingIsReadOnce) {
  auto h = accepted("POST /v1/thumbnails HTTP/1.1\r\nHost: a\r\ncontent-length: 12\r\n\r\n");
  EXPECT_EQ(h.content_length, 12u);
  EXPECT_FALSE(h.chunked);
  h = accepted("POST / HTTP/1.1\r\nContent-Length: 7, 7\r\nContent-Length: 7\r\n\r\n");
  EXPECT_EQ(h.content_length, 7u);
  h = accepted("POST / HTTP/1.1\r\nTransfer-Encoding: Chunked\r\n\r\n");
  EXPECT_TRUE(h.chunked);
  EXPECT_FALSE(h.content_length);
  h = accepted("GET / HTTP/1.0\r\nConnection: Close\r\n\r\n");
  EXPECT_TRUE(h.http10);
  EXPECT_TRUE(h.wants_close);
}

TEST(RequestHead, AmbiguousFramingIsRefused) {
  EXPECT_EQ(refusal("POST / HTTP/1.1\r\nContent-Length: 5\r\nContent-Length: 6\r\n\r\n").code, "invalid_content_length");
  EXPECT_EQ(refusal("POST / HTTP/1.1\r\nContent-Length: 5,6\r\n\r\n").code, "invalid_content_length");
  EXPECT_EQ(refusal("POST / HTTP/1.1\r\nContent-Length: -1\r\n\r\n").code, "invalid_content_length");
  EXPECT_EQ(refusal("POST / HTTP/1.1\r\nContent-Length: 0x10\r\n\r\n").code, "invalid_content_length");
  EXPECT_EQ(refusal("POST / HTTP/1.1\r\nContent-Length: 99999999999999999999\r\n\r\n").code, "invalid_content_length");
  EXPECT_EQ(refusal("POST / HTTP/1.1\r\nContent-Length:\r\n\r\n").code, "invalid_content_length");
  EXPECT_EQ(refusal("POST / HTTP/1.1\r\nContent-Length: 3\r\nTransfer-Encoding: chunked\r\n\r\n").status, 400);
  EXPECT_EQ(refusal("POST / HTTP/1.1\r\nTransfer-Encoding: gzip\r\n\r\n").status, 501);
  EXPECT_EQ(refusal("POST / HTTP/1.1\r\nTransfer-Encoding: chunked\r\nTransfer-Encoding: chunked\r\n\r\n").status, 501);
  EXPECT_EQ(refusal("POST / HTTP/1.0\r\nTransfer-Encoding: chunked\r\n\r\n").status, 400);
  EXPECT_EQ(refusal("POST / HTTP/1.1\r\nContent-Length : 5\r\n\r\n").code, "bad_request");
  EXPECT_EQ(refusal("POST / HTTP/1.1\r\nX: a\r\n folded\r\n\r\n").code, "bad_request");
  EXPECT_EQ(refusal("POST / HTTP/1.1\r\nno colon\r\n\r\n").code, "bad_request");
}

TEST(RequestHead, RequestLineAndLimits) {
  EXPECT_EQ(refusal("GET /\r\n\r\n").code, "bad_request");
  EXPECT_EQ(refusal("GET  / HTTP/1.1\r\n\r\n").code, "bad_request");
  EXPECT_EQ(refusal("GET / HTTP/2.0\r\n\r\n").code, "bad_request");
  EXPECT_EQ(refusal("G(T / HTTP/1.1\r\n\r\n").code, "bad_request");
  EXPECT_EQ(refusal("GET /" + std::string(9000, 'a') + " HTTP/1.1\r\n\r\n").status, 414);
  ConnectionLimits limits;
  limits.max_headers = 3;
  accepted("GET / HTTP/1.1\r\nA: 1\r\nB: 2\r\nC: 3\r\n\r\n", limits);
  EXPECT_EQ(refusal("GET / HTTP/1.1\r\nA: 1\r\nB: 2\r\nC: 3\r\nD: 4\r\n\r\n", limits).status, 431);
  limits = {};
  limits.max_header_bytes = 1024;
  EXPECT_EQ(refusal("GET / HTTP/1.1\r\nA: " + std::string(1100, 'x') + "\r\n\r\n", limits).status, 431);
  EXPECT_EQ(refusal("GET / HTTP/1.1\r\nA: " + std::string(9000, 'x') + "\r\n\r\n").status, 431);
}

TEST(Negotiate, AcceptWeighsQValuesAndSpecificity) {
  EXPECT_EQ(negotiateFormat(""), engine::Format::kPng);
  EXPECT_EQ(negotiateFormat("*/*"), engine::Format::kPng);
  EXPECT_EQ(negotiateFormat("image/svg+xml"), engine::Format::kSvg);
  EXPECT_EQ(negotiateFormat("image/svg+xml;q=0.1, image/png;q=0.9"), engine::Format::kPng);
  EXPECT_EQ(negotiateFormat("image/png;q=0.2, image/svg+xml"), engine::Format::kSvg);
  EXPECT_EQ(negotiateFormat("IMAGE/SVG+XML"), engine::Format::kSvg);
  EXPECT_EQ(negotiateFormat("image/*;q=0.5, image/png;q=0"), engine::Format::kSvg);
  EXPECT_EQ(negotiateFormat("application/json;charset=utf-8;q=0.8, image/*;q=0.7"), engine::Format::kJson);
  EXPECT_EQ(negotiateFormat("image/png;q=0"), std::nullopt);
  EXPECT_EQ(negotiateFormat("text/html"), std::nullopt);
  EXPECT_EQ(negotiateFormat("image/png;q=abc"), std::nullopt);
}

TEST(Negotiate, GzipAndEntityTags) {
  EXPECT_TRUE(acceptsGzip("gzip"));
  EXPECT_TRUE(acceptsGzip("br, gzip;q=0.5"));
  EXPECT_TRUE(acceptsGzip("*"));
  EXPECT_FALSE(acceptsGzip(""));
  EXPECT_FALSE(acceptsGzip("br"));
  EXPECT_FALSE(acceptsGzip("gzip;q=0"));
  EXPECT_FALSE(acceptsGzip("*, gzip;q=0"));
  EXPECT_TRUE(noneMatchHits("\"abc\"", "\"abc\""));
  EXPECT_TRUE(noneMatchHits("W/\"abc\"", "\"abc\""));
  EXPECT_TRUE(noneMatchHits("\"x\", W/\"abc\"", "\"abc\""));
  EXPECT_TRUE(noneMatchHits("*", "\"abc\""));
  EXPECT_FALSE(noneMatchHits("\"abcd\"", "\"abc\""));
  EXPECT_FALSE(noneMatchHits("", "\"abc\""));
}

TEST(Negotiate, QueryMediaTypeAndBearer) {
  auto q = parseQuery("/v1/thumbnails?size=64&fix=0=white&x=a%3Db+c&&flag");
  ASSERT_EQ(q.size(), 4u);
  EXPECT_EQ(q[1], (std::pair<std::string, std::string>{"fix", "0=white"}));
  EXPECT_EQ(q[2], (std::pair<std::string, std::string>{"x", "a=b c"}));
  EXPECT_EQ(q[3], (std::pair<std::string, std::string>{"flag", ""}));
  EXPECT_TRUE(parseQuery("/v1/thumbnails").empty());
  EXPECT_EQ(parseQuery("/?a=%zz%4")[0].second, "%zz%4");
  EXPECT_EQ(mediaType(" Model/GLTF-Binary ; charset=x"), "model/gltf-binary");
  EXPECT_EQ(bearerToken("Bearer abc"), "abc");
  EXPECT_EQ(bearerToken("bearer   abc"), "abc");
  EXPECT_EQ(bearerToken("Basic abc"), std::nullopt);
  EXPECT_EQ(bearerToken("Bearer"), std::nullopt);
}

}  // namespace
}  // namespace bwthumb::server
