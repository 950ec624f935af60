#include "mmm_test.h"

#include <dirent.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#ifndef MMM_SOURCE_DIR
#error "MMM_SOURCE_DIR must be defined by the build"
#endif
#ifndef MMM_BIN_DIR
#error "MMM_BIN_DIR must be defined by the build"
#endif

const char *mmm_test_data_dir(void)
{
    static char buf[4096];
    const char *env = getenv("MMM_DATA_DIR");
    if (env && *env)
        snprintf(buf, sizeof buf, "%s", env);
    else
        snprintf(buf, sizeof buf, "%s/../shared/data", MMM_SOURCE_DIR);
    struct stat st;
    if (stat(buf, &st) != 0 || !S_ISDIR(st.st_mode))
        return NULL;
    return buf;
}

int mmm_test_data_path(char *out, size_t len, const char *rel)
{
    const char *data = mmm_test_data_dir();
    struct stat st;
    if (data)
        snprintf(out, len, "%s/%s", data, rel);
    if (!data || stat(out, &st) != 0) {
        print_message("SKIP: %s not found (set MMM_DATA_DIR or provide ../shared/data)\n", rel);
        return 0;
    }
    return 1;
}

const char *mmm_test_bin_dir(void)
{
    return MMM_BIN_DIR;
}

const char *mmm_test_tmp_dir(void)
{
    static char buf[4096];
    if (!buf[0]) {
        snprintf(buf, sizeof buf, "%s/../test-tmp/%ld", MMM_BIN_DIR, (long)getpid());
        char cmd[4200];
        snprintf(cmd, sizeof cmd, "mkdir -p '%s'", buf);
        if (system(cmd) != 0)
            fail_msg("cannot create %s", buf);
    }
    return buf;
}

int mmm_test_sh(const char *fmt, ...)
{
    char cmd[16384];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(cmd, sizeof cmd, fmt, ap);
    va_end(ap);
    int rc = system(cmd);
    if (rc == -1)
        return -1;
    return WIFEXITED(rc) ? WEXITSTATUS(rc) : 128 + WTERMSIG(rc);
}

int mmm_test_netns_ok(const char **why)
{
    if (mmm_test_sh("command -v unshare >/dev/null 2>&1 && command -v ip >/dev/null 2>&1") != 0) {
        *why = "unshare or ip (util-linux, iproute2) is not installed";
        return 0;
    }
    if (mmm_test_sh("unshare -n sh -c 'ip link set lo up && ip route add 224.0.0.0/4 dev lo' "
                    ">/dev/null 2>&1") != 0) {
        *why = "unshare -n is not permitted here (needs root or user namespaces)";
        return 0;
    }
    return 1;
}

int mmm_test_dir_empty(const char *dir)
{
    DIR *d = opendir(dir);
    assert_non_null(d);
    int n = 0;
    struct dirent *e;
    while ((e = readdir(d)) != NULL)
        if (strcmp(e->d_name, ".") && strcmp(e->d_name, ".."))
            n++;
    closedir(d);
    return n == 0;
}

int mmm_test_file_has(const char *path, const char *needle)
{
    FILE *f = fopen(path, "r");
    assert_non_null(f);
    static char text[65536];
    size_t n = fread(text, 1, sizeof text - 1, f);
    fclose(f);
    text[n] = 0;
    return strstr(text, needle) != NULL;
}
