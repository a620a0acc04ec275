# The hosted board's CI for outside submissions (SUBMITTING.md). Both jobs run one command,
# `langgoal leaderboard review`, that anyone can run locally too (tests/test_leaderboard_review.py).
#  - review (pull requests): validate, store, verify in the bubblewrap sandbox, build the page, write
#    the report. It runs the pull request's code, so it gets no secret and a read-only token; the
#    report goes up as an artifact and leaderboard-comment.yml posts it.
#  - sign (the default branch, after a merge): the same review with the board's key, which signs the
#    verification records; the records and the page are committed back.
name: leaderboard
on:
  pull_request:
    paths: ["leaderboard/submissions/**", "leaderboard/agents/**"]
  push:
    branches: [main]
    paths: ["leaderboard/submissions/**", "leaderboard/agents/**"]
permissions:
  contents: read
jobs:
  review:
    if: github.event_name == 'pull_request'
    runs-on: ubuntu-24.04
    timeout-minutes: 120
    steps:
      - uses: actions/checkout@v4
        with: {fetch-depth: 0}
      - uses: actions/setup-python@v5
        with: {python-version: "3.11"}
      - name: bubblewrap (Ubuntu 24.04 restricts unprivileged user namespaces by default)
        run: |
          sudo apt-get update -qq && sudo apt-get install -y -qq bubblewrap
          sudo sysctl -w kernel.apparmor_restrict_unprivileged_userns=0
      - name: install (CPU torch from PyTorch's own index)
        run: |
          python -m pip install torch==2.13.0 --index-url https://download.pytorch.org/whl/cpu
          python -m pip install -e ".[doom,leaderboard]" -e ./baselines
      - name: review the submissions this pull request adds or changes
        env: {SDL_VIDEODRIVER: dummy, HF_HUB_OFFLINE: "1"}
        run: |
          mapfile -t files < <(git diff --name-only --diff-filter=AM "origin/${{ github.base_ref }}...HEAD" -- 'leaderboard/submissions/*.json')
          if [ "${#files[@]}" -eq 0 ]; then echo "no submission file changed" > review.md; exit 0; fi
          echo "${{ github.event.pull_request.number }}" > pr-number.txt
          langgoal leaderboard review "${files[@]}" --comment review.md --no-progress
      - if: always()
        uses: actions/upload-artifact@v4
        with:
          name: leaderboard-review
          path: |
            review.md
            pr-number.txt
            leaderboard/index.html
            leaderboard/assets/
  sign:
    if: github.event_name == 'push'
    runs-on: ubuntu-24.04
    timeout-minutes: 120
    permissions:
      contents: write
    steps:
      - uses: actions/checkout@v4
        with: {fetch-depth: 2}
      - uses: actions/setup-python@v5
        with: {python-version: "3.11"}
      - run: |
          sudo apt-get update -qq && sudo apt-get install -y -qq bubblewrap
          sudo sysctl -w kernel.apparmor_restrict_unprivileged_userns=0
          python -m pip install torch==2.13.0 --index-url https://download.pytorch.org/whl/cpu
          python -m pip install -e ".[doom,leaderboard]" -e ./baselines
      - name: verify and sign what the merge added, rebuild the page
        env:
          SDL_VIDEODRIVER: dummy
          HF_HUB_OFFLINE: "1"
          LANGGOAL_BOARD_KEY: ${{ secrets.LANGGOAL_BOARD_KEY }}
        run: |
          mapfile -t files < <(git diff --name-only --diff-filter=AM HEAD~1 HEAD -- 'leaderboard/submissions/*.json')
          [ "${#files[@]}" -eq 0 ] && exit 0
          langgoal leaderboard review "${files[@]}" --no-progress
          git config user.name "langgoal-board" && git config user.email "board@users.noreply.github.com"
          git add leaderboard && git commit -m "leaderboard: signed records and page for ${files[*]}" && git push
