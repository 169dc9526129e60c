#include "progress.h"

#include <stdio.h>
#include <unistd.h>

void svo_tool_progress_init(svo_tool_progress *bar, const char *label, int quiet)
{
    bar->label = label;
    bar->enabled = !quiet && isatty(STDERR_FILENO);
    bar->last_permille = -1;
}

void svo_tool_progress_cb(double fraction, void *user)
{
    svo_tool_progress *bar = user;
    if (!bar->enabled)
        return;
    if (fraction < 0.0)
        fraction = 0.0;
    if (fraction > 1.0)
        fraction = 1.0;
    int permille = (int)(fraction * 1000.0);
    if (permille == bar->last_permille)
        return;
    bar->last_permille = permille;
    enum { WIDTH = 40 };
    char cells[WIDTH + 1];
    int filled = permille * WIDTH / 1000;
    for (int i = 0; i < WIDTH; i++)
        cells[i] = i < filled ? '#' : '.';
    cells[WIDTH] = 0;
    fprintf(stderr, "\r%-6s [%s] %5.1f%%", bar->label, cells, permille / 10.0);
    fflush(stderr);
}

void svo_tool_progress_done(svo_tool_progress *bar)
{
    if (bar->enabled && bar->last_permille >= 0)
        fprintf(stderr, "\r%60s\r", "");
    bar->last_permille = -1;
}
