/* Receives the FMU's variadic logger call, formats the message with vsnprintf and hands the
 * finished text to Rust. Rust cannot define a C-variadic function on stable, hence this file.
 * Part of the importer only (feature "import"). */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

typedef void *fmi2ComponentEnvironment;

/* Implemented in Rust (src/import.rs). */
void skipsim_fmi2_log_sink(fmi2ComponentEnvironment env, const char *instance, int status,
                           const char *category, const char *message);

void skipsim_fmi2_logger(fmi2ComponentEnvironment env, const char *instance, int status,
                         const char *category, const char *format, ...) {
    char small[1024];
    va_list args, again;
    if (format == NULL) {
        skipsim_fmi2_log_sink(env, instance, status, category, "(NULL message)");
        return;
    }
    va_start(args, format);
    va_copy(again, args);
    int n = vsnprintf(small, sizeof small, format, args);
    va_end(args);
    if (n < 0) {
        skipsim_fmi2_log_sink(env, instance, status, category, format);
    } else if ((size_t)n < sizeof small) {
        skipsim_fmi2_log_sink(env, instance, status, category, small);
    } else {
        char *big = malloc((size_t)n + 1);
        if (big != NULL) {
            vsnprintf(big, (size_t)n + 1, format, again);
            skipsim_fmi2_log_sink(env, instance, status, category, big);
            free(big);
        } else {
            skipsim_fmi2_log_sink(env, instance, status, category, small);
        }
    }
    va_end(again);
}
