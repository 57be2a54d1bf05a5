/* JSON output for the examples, byte for byte as the `inbetween` tool prints it (nlohmann-json's
 * compact form): numbers in their shortest round-trip form, with nlohmann's layout ("1.0",
 * "0.001", "1e-05"), strings with its escapes. Plain C99, no allocation. */
#ifndef INBETWEEN_EXAMPLES_JSON_OUT_H
#define INBETWEEN_EXAMPLES_JSON_OUT_H

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Prints v in the fewest significant digits that read back as v: as a float when is_float (the
 * tool prints float results so), else as a double. */
static void json_number(FILE* out, double v, int is_float) {
  char text[40], digits[24];
  int precision, exponent, k = 0, n;
  const char* p;
  if (!isfinite(v)) {
    fputs("null", out);
    return;
  }
  if (v == 0.0) {
    fputs(signbit(v) ? "-0.0" : "0.0", out);
    return;
  }
  if (v < 0) {
    fputc('-', out);
    v = -v;
  }
  for (precision = 1; precision <= 17; ++precision) {
    snprintf(text, sizeof text, "%.*e", precision - 1, v);
    if (is_float ? strtof(text, NULL) == (float)v : strtod(text, NULL) == v) break;
  }
  /* text is "D.DDDDe±XX": the digits, then the exponent of the first one. */
  for (p = text; *p != 'e'; ++p) {
    if (*p != '.') digits[k++] = *p;
  }
  while (k > 1 && digits[k - 1] == '0') --k;
  digits[k] = '\0';
  exponent = atoi(p + 1);
  n = exponent + 1; /* where the decimal point goes, counted from the first digit */
  if (k <= n && n <= 15) {
    fprintf(out, "%s%.*s.0", digits, n - k, "000000000000000");
  } else if (0 < n && n <= 15) {
    fprintf(out, "%.*s.%s", n, digits, digits + n);
  } else if (-4 < n && n <= 0) {
    fprintf(out, "0.%.*s%s", -n, "0000", digits);
  } else {
    if (k == 1) {
      fputs(digits, out);
    } else {
      fprintf(out, "%c.%s", digits[0], digits + 1);
    }
    fprintf(out, "e%c%02d", n - 1 < 0 ? '-' : '+', abs(n - 1));
  }
}

static void json_string(FILE* out, const char* s) {
  fputc('"', out);
  for (; *s; ++s) {
    const unsigned char c = (unsigned char)*s;
    switch (c) {
      case '"': fputs("\\\"", out); break;
      case '\\': fputs("\\\\", out); break;
      case '\b': fputs("\\b", out); break;
      case '\f': fputs("\\f", out); break;
      case '\n': fputs("\\n", out); break;
      case '\r': fputs("\\r", out); break;
      case '\t': fputs("\\t", out); break;
      default:
        if (c < 0x20) {
          fprintf(out, "\\u%04x", c);
        } else {
          fputc(c, out);
        }
    }
  }
  fputc('"', out);
}

#endif
