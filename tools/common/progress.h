/* progress.h - a progress bar on stderr, drawn only when stderr is a terminal.
 *
 *   svo_tool_progress bar;
 *   svo_tool_progress_init(&bar, "gen", quiet);
 *   opt.progress = svo_tool_progress_cb; opt.user = &bar;
 *   ...
 *   svo_tool_progress_done(&bar);
 */
#ifndef SVO_TOOL_PROGRESS_H
#define SVO_TOOL_PROGRESS_H

typedef struct svo_tool_progress {
    const char *label;
    int enabled;
    int last_permille;
} svo_tool_progress;

void svo_tool_progress_init(svo_tool_progress *bar, const char *label, int quiet);
/* An svo_progress_fn: user is the svo_tool_progress. */
void svo_tool_progress_cb(double fraction, void *user);
/* Clears the bar's line. */
void svo_tool_progress_done(svo_tool_progress *bar);

#endif
