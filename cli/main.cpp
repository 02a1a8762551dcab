// SPDX-License-Identifier: GPL-3.0-or-later
#include <cstdio>
int main() {
  std::fprintf(stderr, "bwthumb: no command yet\n");
  return 2;
}
