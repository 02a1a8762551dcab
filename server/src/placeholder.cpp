// SPDX-License-Identifier: GPL-3.0-or-later
// Server library (grows with the HTTP issue).
namespace bwthumb::server {}
