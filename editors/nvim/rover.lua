-- Neovim (0.7 or later) set-up for rover missions: `.mis` files get the
-- filetype `rover` and `rover lsp` as their language server, rooted at the
-- folder that holds missions/ and maps/. Put this file in
-- ~/.config/nvim/plugin/ (or `:luafile` it), with `rover` on PATH.
vim.cmd([[autocmd BufRead,BufNewFile *.mis setfiletype rover]])
vim.cmd([[autocmd FileType rover setlocal commentstring=#\ %s]])

vim.api.nvim_create_autocmd('FileType', {
  pattern = 'rover',
  callback = function(args)
    local file = vim.api.nvim_buf_get_name(args.buf)
    local dir = vim.fs and vim.fs.dirname(file) or vim.fn.fnamemodify(file, ':h')
    -- The workspace: the nearest folder upwards with missions/ or maps/.
    local root = dir
    while root ~= '/' and vim.fn.isdirectory(root .. '/missions') == 0
      and vim.fn.isdirectory(root .. '/maps') == 0 do
      root = vim.fn.fnamemodify(root, ':h')
    end
    if root == '/' then root = dir end
    local config = { name = 'rover', cmd = { 'rover', 'lsp' }, root_dir = root }
    if vim.lsp.start then
      vim.lsp.start(config) -- 0.8+: one server per root, reused
    else
      local id = vim.lsp.start_client(config)
      if id then vim.lsp.buf_attach_client(args.buf, id) end
    end
  end,
})
-- Format on save through rover fmt's code:
-- vim.cmd([[autocmd BufWritePre *.mis lua vim.lsp.buf.formatting_sync()]])
