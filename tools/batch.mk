# tools/batch.mk - a manifest of volume assets as make targets: gen -> pack -> thumbnail.
#
#   make -f tools/batch.mk -j4 MANIFEST=examples/seed-sweep.manifest [OUT=dir]
#
# Each asset NAME becomes OUT/NAME.svol, OUT/NAME.svo, OUT/NAME.png and OUT/NAME.json, and
# OUT/summary.csv + OUT/summary.json sum them all up (see the README, "Batch assets").
# Incremental: each stage depends on a stamp holding its text in the manifest (rewritten
# only when that text changes), on the stage before it, on the tool binary and, for an
# import, on its input file (when that is missing, the import runs and fails with the
# tool's message); a rerun with nothing changed runs nothing. Parallel with -j
# (assets are independent). A failing asset fails alone (the asset targets are built with
# -k) with its message, the summary is still written, and make exits non-zero.
# All the per-asset work is tools/batch-asset.sh, which tools/batch-slurm.sh runs too.
#
# Variables: MANIFEST (required); OUT (default batch-out/<manifest name>); BIN (the tools'
# folder, default $SVO_BUILD_DIR/bin or build/bin beside this file); VIEW (svo-view,
# default BIN/svo-view); THUMBNAILS=auto|yes|no (auto: when svo-view exists, else a
# warning); THREADS (svo-gen/svo-view --threads; the outputs do not depend on it).
# No spaces in MANIFEST, OUT or BIN.

SELF := $(abspath $(lastword $(MAKEFILE_LIST)))
ROOT := $(abspath $(dir $(SELF))..)

ifndef MANIFEST
$(error batch.mk: give MANIFEST=file (one asset per line; see the README, "Batch assets"))
endif
OUT ?= batch-out/$(basename $(notdir $(MANIFEST)))
O := $(patsubst %/,%,$(OUT))
BIN ?= $(or $(SVO_BUILD_DIR),$(ROOT)/build)/bin
VIEW ?= $(BIN)/svo-view
THUMBNAILS ?= auto
THREADS ?=

ASSET = SVO_BIN='$(BIN)' SVO_VIEW='$(VIEW)' SVO_THUMBNAILS='$(THUMBNAILS)' SVO_THREADS='$(THREADS)' \
        sh '$(ROOT)/tools/batch-asset.sh'

$(foreach t,svo-gen svo-pack,$(if $(wildcard $(BIN)/$(t)),,$(error batch.mk: $(BIN)/$(t) not found (build the tools with tools/dev build, or give BIN=folder))))

ifeq ($(THUMBNAILS),no)
thumbs :=
else ifneq ($(wildcard $(VIEW)),)
thumbs := yes
else ifeq ($(THUMBNAILS),yes)
$(error batch.mk: thumbnails need svo-view, not found at $(VIEW) (build with -DSVO_WITH_VIEWER=ON, or THUMBNAILS=no))
else ifndef BATCH_SUB
$(warning batch.mk: thumbnails need svo-view, not found at $(VIEW): building gen and pack only (build svo-view, -DSVO_WITH_VIEWER=ON, and rerun for the thumbnails; THUMBNAILS=no silences this))
thumbs :=
else
thumbs :=
endif

# Validate the manifest and refresh the stamps before make looks at any date (once: the
# sub-makes of `all` get BATCH_SUB=1).
ifndef BATCH_SUB
$(shell $(ASSET) prepare '$(MANIFEST)' '$(O)' >&2)
ifneq ($(.SHELLSTATUS),0)
$(error batch.mk: $(MANIFEST) has errors (above); nothing was built)
endif
endif
.DEFAULT_GOAL := all
include $(O)/.batch/assets.mk

B := $(O)/.batch
finals := $(foreach a,$(BATCH_ASSETS),$(if $(thumbs),$(O)/$(a).png,$(B)/$(a).pack.json))

.PHONY: all assets summary clean batch-missing-input
batch-missing-input: ;
.SECONDARY:
.DELETE_ON_ERROR:

# The assets with -k (a failing one does not stop the others), then the summary either way.
all:
	@rc=0; $(MAKE) -s --no-print-directory -k -f '$(SELF)' BATCH_SUB=1 assets || rc=$$?; \
	$(MAKE) -s --no-print-directory -f '$(SELF)' BATCH_SUB=1 summary || rc=1; exit $$rc

assets: $(finals)

summary: $(O)/summary.csv

# Remade when an asset's record, error or the manifest's asset list changes.
$(O)/summary.csv: $(B)/assets.mk $(wildcard $(finals) $(foreach a,$(BATCH_ASSETS),$(B)/$(a).*.err $(O)/$(a).json))
	@$(ASSET) summary '$(MANIFEST)' '$(O)'

$(B)/%.gen.json: $(B)/%.gen $(BIN)/svo-gen
	@$(ASSET) gen '$*' '$(O)'

$(B)/%.pack.json: $(B)/%.gen.json $(B)/%.pack $(BIN)/svo-pack
	@$(ASSET) pack '$*' '$(O)'

$(O)/%.png: $(B)/%.pack.json $(B)/%.view $(VIEW)
	@$(ASSET) thumb '$*' '$(O)'

# Everything the manifest's assets made in OUT (other files there are left alone).
clean:
	rm -f $(foreach a,$(BATCH_ASSETS),$(O)/$(a).svol $(O)/$(a).svo $(O)/$(a).png $(O)/$(a).json $(B)/$(a).*) \
	      $(O)/summary.csv $(O)/summary.json $(B)/assets.mk
